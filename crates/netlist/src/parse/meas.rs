//! Output cards: `.save`/`.print`/`.probe` (the node voltages to write)
//! and `.meas tran` (measurements of the transient), with the probes,
//! `key=value` settings and crossing conditions `.meas` shares.

use super::card::{is_at, CardCtx};
use super::{codes, Parser};
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::lex::{Tok, TokKind};

impl Parser {
    /// `.save v(a) i(v1)…`, `.print tran v(a)…`: the node voltages and
    /// voltage-source currents become the default output columns, in card
    /// order. `all` and other output variables are ignored with a warning.
    pub(super) fn save(
        &mut self,
        cx: &CardCtx,
        dir: &str,
        after: usize,
    ) -> Result<Option<Item>, Diagnostic> {
        let toks = cx.tokens(after)?;
        let mut names = Vec::new();
        let mut skipped: Vec<String> = Vec::new();
        let mut i = 0;
        while i < toks.len() {
            let t = &toks[i];
            let w = t.word().map(str::to_ascii_lowercase);
            if (dir == "print" || dir == "probe")
                && i == 0
                && matches!(w.as_deref(), Some("tran" | "dc" | "op" | "ac"))
            {
                i += 1;
                continue;
            }
            if matches!(w.as_deref(), Some("v" | "i")) && is_at(&toks, i + 1, &TokKind::LParen) {
                if let (Some(n), Some(close)) = (toks.get(i + 2), toks.get(i + 3)) {
                    if close.kind == TokKind::RParen && n.word().is_some() {
                        names.push(Probe {
                            pos: cx.name(n).unwrap(),
                            neg: None,
                            current: w.as_deref() == Some("i"),
                        });
                        i += 4;
                        continue;
                    }
                }
            }
            // Anything else: skip one output variable (a word and its parentheses).
            let start = t.lo;
            let mut end = t.hi;
            i += 1;
            if is_at(&toks, i, &TokKind::LParen) {
                while i < toks.len() {
                    end = toks[i].hi;
                    i += 1;
                    if toks[i - 1].kind == TokKind::RParen {
                        break;
                    }
                }
            }
            skipped.push(cx.card.text[start..end].to_string());
        }
        if !skipped.is_empty() {
            self.error(
                Diagnostic::warning(
                    codes::IGNORED,
                    format!("`.{dir}`: {} ignored", skipped.join(" ")),
                )
                .at(cx.card.full_span())
                .note("sncircuit's output columns are node voltages v(node) and voltage-source currents i(vname); `all` and other variables are not written"),
            );
        }
        Ok((!names.is_empty()).then_some(Item::Save(names)))
    }

    /// `.meas tran NAME find V(x) at=T | when V(x)=V [rise|fall|cross=N]
    /// [td=T] | avg|min|max|pp|rms|integ V(x) [from=T] [to=T] | trig COND
    /// targ COND`.
    pub(super) fn meas(&mut self, cx: &CardCtx, after: usize) -> Result<Option<Item>, Diagnostic> {
        let toks = cx.tokens(after)?;
        let help = "write .meas tran NAME find V(x) at=1m, … when V(x)=0.5 rise=1, … max V(x) from=0 to=1m, … trig V(a) val=0.5 rise=1 targ V(b) val=0.5 rise=1";
        let mut i = 0;
        let Some(a) = toks.first().and_then(|t| t.word()) else {
            return Err(Diagnostic::error(
                codes::MISSING_FIELD,
                "`.meas` needs an analysis and a name",
            )
            .at(cx.card.full_span())
            .help(help));
        };
        if !a.eq_ignore_ascii_case("tran") {
            self.error(
                Diagnostic::warning(
                    codes::IGNORED,
                    format!("`.meas {a}` ignored: sncircuit measures transients only"),
                )
                .at(cx.tspan(&toks[0])),
            );
            return Ok(None);
        }
        i += 1;
        let Some(name) = toks.get(i).and_then(|t| cx.name(t)) else {
            return Err(
                Diagnostic::error(codes::MISSING_FIELD, "`.meas tran` needs a name")
                    .at(cx.card.full_span())
                    .help(help),
            );
        };
        i += 1;
        let Some(kt) = toks.get(i) else {
            return Err(Diagnostic::error(
                codes::MISSING_FIELD,
                format!("`.meas tran {}` measures nothing", name.text),
            )
            .at(name.span)
            .help(help));
        };
        let kw = kt.word().map(str::to_ascii_lowercase).unwrap_or_default();
        i += 1;
        let kind = meas_kind(cx, &toks, &mut i, &kw, kt, help)?;
        if let Some(t) = toks.get(i) {
            return Err(
                Diagnostic::error(codes::EXTRA_TOKENS, "unexpected text in `.meas`")
                    .at(cx.span(t.lo, toks.last().unwrap().hi))
                    .help(help),
            );
        }
        Ok(Some(Item::Meas(Box::new(MeasDef {
            name,
            kind,
            span: cx.card.full_span(),
        }))))
    }
}

/// The measurement of a `.meas tran` card after its name: the form's
/// keyword `kw` (the token `kt`) and what follows it from `toks[*i]`.
fn meas_kind(
    cx: &CardCtx,
    toks: &[Tok],
    i: &mut usize,
    kw: &str,
    kt: &Tok,
    help: &str,
) -> Result<MeasKind, Diagnostic> {
    Ok(match kw {
        "find" => {
            let probe = meas_probe(cx, toks, i)?;
            let kv = meas_keys(cx, toks, i)?;
            let Some(at) = kv.iter().find(|(k, _)| k == "at").map(|(_, v)| v.clone()) else {
                return Err(Diagnostic::error(codes::MISSING_FIELD, "`find` needs at=TIME")
                    .at(cx.card.full_span())
                    .help("write .meas tran v1ms find V(out) at=1m (find … when … is not supported)"));
            };
            MeasKind::FindAt { probe, at }
        }
        "when" => MeasKind::When(meas_cond(cx, toks, i)?),
        "avg" | "min" | "max" | "pp" | "rms" | "integ" | "integral" => {
            let stat = match kw {
                "avg" => MeasStat::Avg,
                "min" => MeasStat::Min,
                "max" => MeasStat::Max,
                "pp" => MeasStat::Pp,
                "rms" => MeasStat::Rms,
                _ => MeasStat::Integ,
            };
            let probe = meas_probe(cx, toks, i)?;
            let kv = meas_keys(cx, toks, i)?;
            let get = |k: &str| kv.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
            MeasKind::Stat {
                stat,
                probe,
                from: get("from"),
                to: get("to"),
            }
        }
        "trig" => {
            let trig = meas_cond(cx, toks, i)?;
            if !toks
                .get(*i)
                .and_then(|t| t.word())
                .is_some_and(|w| w.eq_ignore_ascii_case("targ"))
            {
                return Err(Diagnostic::error(
                    codes::MISSING_FIELD,
                    "`trig` needs a `targ` condition",
                )
                .at(cx.card.full_span())
                .help(help));
            }
            *i += 1;
            let targ = meas_cond(cx, toks, i)?;
            MeasKind::TrigTarg {
                trig: Box::new(trig),
                targ: Box::new(targ),
            }
        }
        _ => {
            return Err(Diagnostic::error(
                codes::BAD_VALUE,
                format!("`.meas` form `{kw}` is not supported"),
            )
            .at(cx.tspan(kt))
            .help(
                "sncircuit measures: find … at=, when, avg, min, max, pp, rms, integ, trig … targ",
            ))
        }
    })
}

/// `V(a)`, `V(a,b)` or `I(vname)` at `toks[*i]`.
fn meas_probe(cx: &CardCtx, toks: &[Tok], i: &mut usize) -> Result<Probe, Diagnostic> {
    let bad = |t: Option<&Tok>| {
        Diagnostic::error(
            codes::BAD_VALUE,
            "expected a node voltage V(node) or V(node,node), or a source current I(vname)",
        )
        .at(t
            .map(|t| cx.tspan(t))
            .unwrap_or_else(|| cx.card.full_span()))
        .help("`.meas` measures node voltages V(…) and voltage-source currents I(vname)")
    };
    let v = toks.get(*i);
    let current = v
        .and_then(|t| t.word())
        .is_some_and(|w| w.eq_ignore_ascii_case("i"));
    if !(current
        || v.and_then(|t| t.word())
            .is_some_and(|w| w.eq_ignore_ascii_case("v")))
        || !is_at(toks, *i + 1, &TokKind::LParen)
    {
        return Err(bad(v));
    }
    let Some(pos) = toks.get(*i + 2).and_then(|t| cx.name(t)) else {
        return Err(bad(toks.get(*i + 2)));
    };
    let mut j = *i + 3;
    let mut neg = None;
    if !current && is_at(toks, j, &TokKind::Comma) {
        neg = toks.get(j + 1).and_then(|t| cx.name(t));
        if neg.is_none() {
            return Err(bad(toks.get(j + 1)));
        }
        j += 2;
    }
    if !is_at(toks, j, &TokKind::RParen) {
        return Err(bad(toks.get(j)));
    }
    *i = j + 1;
    Ok(Probe { pos, neg, current })
}

/// `key=value` pairs of a `.meas` card (keys lower case; `last` is kept as
/// the value −1).
fn meas_keys(
    cx: &CardCtx,
    toks: &[Tok],
    i: &mut usize,
) -> Result<Vec<(String, SExpr)>, Diagnostic> {
    let mut out = Vec::new();
    while let (Some(k), Some(eq), Some(v)) = (toks.get(*i), toks.get(*i + 1), toks.get(*i + 2)) {
        let Some(kw) = k.word().map(str::to_ascii_lowercase) else {
            break;
        };
        if eq.kind != TokKind::Eq
            || !matches!(
                kw.as_str(),
                "at" | "val" | "rise" | "fall" | "cross" | "td" | "from" | "to"
            )
        {
            break;
        }
        let value = if v.word().is_some_and(|w| w.eq_ignore_ascii_case("last")) {
            SExpr::num(-1.0, cx.tspan(v))
        } else {
            cx.value_or_name(v, &format!("a value for `{kw}`"))?
        };
        out.push((kw, value));
        *i += 3;
    }
    Ok(out)
}

/// `V(x)=value [keys]` or `V(x) val=value [keys]`.
fn meas_cond(cx: &CardCtx, toks: &[Tok], i: &mut usize) -> Result<MeasCond, Diagnostic> {
    let probe = meas_probe(cx, toks, i)?;
    let mut val = None;
    if is_at(toks, *i, &TokKind::Eq) {
        let Some(v) = toks.get(*i + 1) else {
            return Err(Diagnostic::error(
                codes::MISSING_FIELD,
                "a `.meas` condition needs a value",
            )
            .at(cx.card.full_span()));
        };
        val = Some(cx.value_or_name(v, "a crossing value")?);
        *i += 2;
    }
    let kv = meas_keys(cx, toks, i)?;
    let get = |k: &str| kv.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    let val = val.or_else(|| get("val")).ok_or_else(|| {
        Diagnostic::error(
            codes::MISSING_FIELD,
            "a `.meas` condition needs a value: V(x)=v or val=v",
        )
        .at(cx.card.full_span())
    })?;
    let n = |e: Option<SExpr>| -> Result<Option<u32>, Diagnostic> {
        match e {
            None => Ok(Some(1)),
            Some(SExpr {
                kind: SExprKind::Num(-1.0),
                ..
            }) => Ok(None),
            Some(SExpr {
                kind: SExprKind::Num(x),
                span,
            }) => {
                if x >= 1.0 && x.fract() == 0.0 && x < 1e9 {
                    Ok(Some(x as u32))
                } else {
                    Err(Diagnostic::error(
                        codes::BAD_VALUE,
                        "rise=, fall= and cross= count crossings from 1 (or last)",
                    )
                    .at(span))
                }
            }
            Some(e) => Err(Diagnostic::error(
                codes::BAD_VALUE,
                "rise=, fall= and cross= take a number or last",
            )
            .at(e.span)),
        }
    };
    let crossing = if let Some(e) = get("rise") {
        Crossing::Rise(n(Some(e))?)
    } else if let Some(e) = get("fall") {
        Crossing::Fall(n(Some(e))?)
    } else {
        Crossing::Cross(n(get("cross"))?)
    };
    Ok(MeasCond {
        probe,
        val,
        crossing,
        td: get("td"),
    })
}
