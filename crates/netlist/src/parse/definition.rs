//! Definition cards: `.param`, `.func`, `.model` and `.ic`.

use super::card::CardCtx;
use super::codes;
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::expr;
use crate::lex::{Tok, TokKind};

pub(super) fn parse_params(cx: &CardCtx, after: usize) -> Result<Vec<Param>, Diagnostic> {
    let text = cx.card.text.as_str();
    let mut out = Vec::new();
    let mut pos = after;
    loop {
        let rest = &text[pos..];
        let trimmed = rest.trim_start_matches(|c: char| c.is_whitespace() || c == ',');
        pos += rest.len() - trimmed.len();
        if trimmed.is_empty() {
            break;
        }
        let nlen = trimmed
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(trimmed.len());
        if nlen == 0 || !trimmed.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') {
            return Err(
                Diagnostic::error(codes::BAD_PARAM, "expected a parameter name")
                    .at(cx.span(pos, pos + 1))
                    .label("not a name")
                    .help("write .param name=value"),
            );
        }
        let name = Name {
            text: trimmed[..nlen].to_ascii_lowercase(),
            span: cx.span(pos, pos + nlen),
        };
        pos += nlen;
        let rest = &text[pos..];
        let t = rest.trim_start();
        pos += rest.len() - t.len();
        let Some(t) = t.strip_prefix('=') else {
            return Err(Diagnostic::error(
                codes::BAD_PARAM,
                format!("`.param {}` has no `=`", name.text),
            )
            .at(name.span)
            .label("expected `=` after this")
            .help("write .param name=value"));
        };
        pos += 1;
        let lead = t.len() - t.trim_start().len();
        pos += lead;
        let t = t.trim_start();
        if t.is_empty() {
            return Err(Diagnostic::error(
                codes::BAD_PARAM,
                format!("parameter `{}` has no value", name.text),
            )
            .at(name.span)
            .help("write a value or {expression} after `=`"));
        }
        let (e, used) = if let Some(inner) = t.strip_prefix('\'') {
            let Some(end) = inner.find('\'') else {
                return Err(
                    Diagnostic::error(codes::LEX, "unclosed quote `'`").at(cx.span(pos, pos + 1))
                );
            };
            let e = expr::parse(&inner[..end], pos + 1).map_err(|e| cx.expr_err(e))?;
            (e, end + 2)
        } else {
            let (e, rest) = expr::parse_prefix(t, pos).map_err(|e| cx.expr_err(e))?;
            // `parse_prefix` skips the blanks after the expression; stop before
            // them so that the separator check below sees them.
            (e, t[..t.len() - rest.len()].trim_end().len())
        };
        out.push(Param {
            name,
            value: cx.sexpr(&e),
        });
        pos += used;
        // Something must separate definitions.
        let rest = &text[pos..];
        if !rest.is_empty() && !rest.starts_with(|c: char| c.is_whitespace() || c == ',') {
            return Err(Diagnostic::error(
                codes::EXPR_SYNTAX,
                "unexpected text after the parameter value",
            )
            .at(cx.span(pos, pos + 1))
            .help("separate definitions with blanks: .param a=1 b=2"));
        }
    }
    if out.is_empty() {
        return Err(
            Diagnostic::error(codes::MISSING_FIELD, "`.param` defines nothing")
                .at(cx.card.full_span())
                .help("write .param name=value"),
        );
    }
    Ok(out)
}

/// `.func name(a,b) {body}` or `.func name(a,b) = body`.
pub(super) fn parse_func(cx: &CardCtx, after: usize) -> Result<FuncDef, Diagnostic> {
    let text = cx.card.text.as_str();
    let rest = &text[after..];
    let t = rest.trim_start();
    let mut pos = after + (rest.len() - t.len());
    let nlen = t
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(t.len());
    if nlen == 0 {
        return Err(
            Diagnostic::error(codes::MISSING_FIELD, "`.func` needs a name")
                .at(cx.card.full_span())
                .help("write .func name(x) {expression of x}"),
        );
    }
    let name = Name {
        text: t[..nlen].to_ascii_lowercase(),
        span: cx.span(pos, pos + nlen),
    };
    pos += nlen;
    let r = &text[pos..];
    let t = r.trim_start();
    pos += r.len() - t.len();
    let Some(t) = t.strip_prefix('(') else {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("`.func {}` needs an argument list", name.text),
        )
        .at(name.span)
        .label("expected `(` after the name")
        .help("write .func name(x) {expression of x}"));
    };
    pos += 1;
    let Some(close) = t.find(')') else {
        return Err(
            Diagnostic::error(codes::LEX, "unclosed `(` in the argument list")
                .at(cx.span(pos - 1, pos))
                .help("write .func name(x, y) {…}"),
        );
    };
    let mut args = Vec::new();
    let mut apos = pos;
    for a in t[..close].split(',') {
        let lead = a.len() - a.trim_start().len();
        let an = a.trim();
        if an.is_empty() && close == 0 {
            break;
        }
        if an.is_empty()
            || !an.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            || an.starts_with(|c: char| c.is_ascii_digit())
        {
            return Err(Diagnostic::error(
                codes::BAD_PARAM,
                format!("`{an}` is not a valid argument name"),
            )
            .at(cx.span(apos + lead, apos + lead + an.len().max(1)))
            .help("argument names are identifiers: .func f(x, y) {x*y}"));
        }
        args.push(Name {
            text: an.to_ascii_lowercase(),
            span: cx.span(apos + lead, apos + lead + an.len()),
        });
        apos += a.len() + 1;
    }
    pos += close + 1;
    let r = &text[pos..];
    let mut t = r.trim_start();
    pos += r.len() - t.len();
    if let Some(x) = t.strip_prefix('=') {
        let lead = x.len() - x.trim_start().len();
        pos += 1 + lead;
        t = x.trim_start();
    }
    if t.is_empty() {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("`.func {}` has no body", name.text),
        )
        .at(name.span)
        .help("write .func name(x) {expression of x}"));
    }
    let (body, base) = if t.len() >= 2 && t.starts_with('\'') && t.ends_with('\'') {
        (&t[1..t.len() - 1], pos + 1)
    } else {
        (t, pos)
    };
    let e = expr::parse(body, base).map_err(|e| cx.expr_err(e))?;
    Ok(FuncDef {
        name,
        args,
        body: cx.sexpr(&e),
        span: cx.card.full_span(),
    })
}

/// `.model NAME FAMILY [(] k=v ... [)]`; for `pwl`: `(x,y) (x,y) ...` pairs,
/// a flat `x y x y` list, or `file="table.csv"`.
pub(super) fn parse_model(cx: &CardCtx, after: usize) -> Result<ModelDef, Diagnostic> {
    let toks = cx.tokens(after)?;
    let help = "write .model NAME FAMILY(param=value ...), e.g. .model fte power(w=3 alpha=0.4)";
    let Some(nt) = toks.first() else {
        return Err(
            Diagnostic::error(codes::MISSING_FIELD, "`.model` needs a name and a family")
                .at(cx.card.full_span())
                .help(help),
        );
    };
    let name = cx.name(nt).ok_or_else(|| {
        Diagnostic::error(codes::BAD_VALUE, "expected a model name")
            .at(cx.tspan(nt))
            .help(help)
    })?;
    let Some(ft) = toks.get(1) else {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("`.model {}` needs a family", name.text),
        )
        .at(name.span)
        .label("expected a family after the name")
        .help(help));
    };
    let family = cx.name(ft).ok_or_else(|| {
        Diagnostic::error(codes::BAD_VALUE, "expected a model family")
            .at(cx.tspan(ft))
            .help(help)
    })?;
    let rest = &toks[2..];
    let (params, table) = if family.text == "pwl" {
        (vec![], pwl_table(cx, rest, &name)?)
    } else {
        (cx.params(rest, "model")?, ModelTable::None)
    };
    Ok(ModelDef {
        name,
        family,
        params,
        table,
        span: cx.card.full_span(),
    })
}

/// The table of pwl model `name`: `file="table.csv"` alone, or points
/// (parentheses and commas are separators).
fn pwl_table(cx: &CardCtx, rest: &[Tok], name: &Name) -> Result<ModelTable, Diagnostic> {
    let vals: Vec<&Tok> = rest
        .iter()
        .filter(|t| !matches!(t.kind, TokKind::LParen | TokKind::RParen | TokKind::Comma))
        .collect();
    if rest
        .iter()
        .any(|t| t.word().is_some_and(|w| w.eq_ignore_ascii_case("file")))
    {
        if let [k, eq, v] = vals.as_slice() {
            if k.word().is_some_and(|w| w.eq_ignore_ascii_case("file")) && eq.kind == TokKind::Eq {
                let path = match &v.kind {
                    TokKind::Str(s) => s.clone(),
                    TokKind::Word(w) => w.clone(),
                    _ => {
                        return Err(Diagnostic::error(
                            codes::BAD_VALUE,
                            "expected a file name after file=",
                        )
                        .at(cx.tspan(v))
                        .help("write file=\"table.csv\""))
                    }
                };
                return Ok(ModelTable::File {
                    path,
                    span: cx.tspan(v),
                });
            }
        }
        return Err(Diagnostic::error(
            codes::BAD_PARAM,
            "a file-based pwl model takes only file=\"...\"",
        )
        .at(cx.card.full_span())
        .help("write .model fe pwl file=\"fe.csv\""));
    }
    if vals.is_empty() {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("pwl model `{}` has no points", name.text),
        )
        .at(cx.card.full_span())
        .help("write .model fe pwl (-1,-2) (0,0) (1,2)  or  .model fe pwl file=\"fe.csv\""));
    }
    if vals.len() % 2 == 1 {
        return Err(Diagnostic::error(
            codes::BAD_VALUE,
            format!("pwl model `{}` has an odd number of values", name.text),
        )
        .at(cx.tspan(vals[vals.len() - 1]))
        .label("this value has no partner")
        .help("points are (tension, current) pairs"));
    }
    let mut pts = Vec::new();
    for pair in vals.chunks(2) {
        pts.push((
            cx.value(pair[0], "a tension")?,
            cx.value(pair[1], "a current")?,
        ));
    }
    Ok(ModelTable::Points(pts))
}

/// `.ic V(a)=1 V(b)={x}`.
pub(super) fn parse_ic(cx: &CardCtx, after: usize) -> Result<Vec<IcDef>, Diagnostic> {
    let toks = cx.tokens(after)?;
    let help = "write .ic V(node)=value ...";
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if t.kind == TokKind::Comma {
            i += 1;
            continue;
        }
        let ok_v = t.word().is_some_and(|w| w.eq_ignore_ascii_case("v"));
        let (Some(lp), Some(n), Some(rp), Some(eq), Some(v)) = (
            toks.get(i + 1),
            toks.get(i + 2),
            toks.get(i + 3),
            toks.get(i + 4),
            toks.get(i + 5),
        ) else {
            return Err(Diagnostic::error(codes::BAD_PARAM, "malformed `.ic` entry")
                .at(cx.span(t.lo, toks.last().unwrap().hi))
                .help(help));
        };
        if !ok_v
            || lp.kind != TokKind::LParen
            || n.word().is_none()
            || rp.kind != TokKind::RParen
            || eq.kind != TokKind::Eq
        {
            return Err(Diagnostic::error(codes::BAD_PARAM, "malformed `.ic` entry")
                .at(cx.span(t.lo, v.hi))
                .label("expected V(node)=value")
                .help(help));
        }
        out.push(IcDef {
            node: cx.name(n).unwrap(),
            value: cx.value(v, "an initial voltage")?,
            span: cx.span(t.lo, v.hi),
        });
        i += 6;
    }
    if out.is_empty() {
        return Err(
            Diagnostic::error(codes::MISSING_FIELD, "`.ic` sets nothing")
                .at(cx.card.full_span())
                .help(help),
        );
    }
    Ok(out)
}
