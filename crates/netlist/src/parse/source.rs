//! `V` and `I` cards after their nodes: the DC value, the `AC` part
//! (ignored with a warning) and the transient waveform `PULSE`, `SIN`,
//! `EXP` or `PWL`, each read by its own function; `Parser::source` loops
//! over the parts in any order, as ngspice.

use super::card::{is_at, CardCtx};
use super::{codes, Parser};
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::lex::{self, Tok, TokKind};

impl Parser {
    /// The value part of a V or I card: `[DC] v` or `DC=v`, at most one
    /// waveform `PULSE(…)`, `SIN(…)`, `EXP(…)`, `PWL(…) [r=…] [td=…]`
    /// (parentheses optional, commas optional), and an `AC mag [phase]`
    /// part that is ignored with a warning. Any order, as ngspice. `noun`
    /// names the source in messages ("voltage source").
    pub(super) fn source(
        &mut self,
        cx: &CardCtx,
        el: &mut Element,
        rest: &[Tok],
        noun: &str,
    ) -> Result<(), Diagnostic> {
        let mut i = 0;
        while i < rest.len() {
            let t = &rest[i];
            let k = t.word().map(str::to_ascii_lowercase);
            i = match k.as_deref() {
                Some("dc") => dc_value(cx, el, rest, i, noun)?,
                Some("ac") => self.ac_part(cx, el, rest, i),
                Some(w @ ("pulse" | "sin" | "exp" | "pwl")) => {
                    let kind = match w {
                        "pulse" => WaveKind::Pulse,
                        "sin" => WaveKind::Sin,
                        "exp" => WaveKind::Exp,
                        _ => WaveKind::Pwl,
                    };
                    waveform(cx, el, rest, i, kind, noun)?
                }
                Some(w @ ("sffm" | "am" | "trnoise" | "trrandom" | "external")) => {
                    return Err(Diagnostic::error(
                        codes::UNSUPPORTED_SOURCE,
                        format!("`{}` sources are not supported", w.to_ascii_uppercase()),
                    )
                    .at(cx.tspan(t))
                    .label("unsupported waveform")
                    .help("sncircuit sources are DC, PULSE, SIN, EXP or PWL"));
                }
                _ if is_value(t) && el.value.is_none() && el.wave.is_none() => {
                    el.value = Some(cx.value(t, "a source value")?);
                    i + 1
                }
                _ => {
                    return Err(Diagnostic::error(
                        codes::EXTRA_TOKENS,
                        format!(
                            "unexpected `{}` in {noun} `{}`",
                            &cx.card.text[t.lo..t.hi],
                            el.name.text
                        ),
                    )
                    .at(cx.span(t.lo, rest.last().unwrap().hi))
                    .help(
                        "a source is written V1 n+ n- [DC] value [PULSE(…)|SIN(…)|EXP(…)|PWL(…)]",
                    ));
                }
            };
        }
        if el.value.is_none() && el.wave.is_none() {
            return Err(Diagnostic::error(
                codes::MISSING_FIELD,
                format!("{noun} `{}` has no value", el.name.text),
            )
            .at(cx.card.full_span())
            .help("write V1 a 0 DC 5 or V1 a 0 PULSE(0 5 1m 1u 1u 1m 2m)"));
        }
        Ok(())
    }

    /// `AC [=] mag [,] [phase]` at `rest[i]`: skipped with a warning;
    /// returns the index after it.
    fn ac_part(&mut self, cx: &CardCtx, el: &Element, rest: &[Tok], i: usize) -> usize {
        let mut j = i + 1;
        if is_at(rest, j, &TokKind::Eq) {
            j += 1;
        }
        let mut n = 0;
        while n < 2 {
            match rest.get(j) {
                Some(t) if t.kind == TokKind::Comma => j += 1,
                Some(t) if is_value(t) => {
                    j += 1;
                    n += 1;
                }
                _ => break,
            }
        }
        self.error(
            Diagnostic::warning(
                codes::IGNORED,
                format!("the AC part of `{}` is ignored", el.name.text),
            )
            .at(cx.span(rest[i].lo, rest[j.max(i + 1) - 1].hi))
            .note("sncircuit runs .op, .dc and .tran; AC analyses are outside its networks"),
        );
        j
    }
}

/// A number word or an expression: a source value.
fn is_value(t: &Tok) -> bool {
    match &t.kind {
        TokKind::Word(w) => lex::number_prefix(w).is_some(),
        TokKind::Expr { .. } => true,
        _ => false,
    }
}

/// `DC [=] value` at `rest[i]`; returns the index after it.
fn dc_value(
    cx: &CardCtx,
    el: &mut Element,
    rest: &[Tok],
    i: usize,
    noun: &str,
) -> Result<usize, Diagnostic> {
    let t = &rest[i];
    let name = &el.name.text;
    let mut j = i + 1;
    if is_at(rest, j, &TokKind::Eq) {
        j += 1;
    }
    let Some(v) = rest.get(j) else {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("`DC` on {noun} `{name}` has no value"),
        )
        .at(cx.tspan(t))
        .help("write V1 a 0 DC 5"));
    };
    if el.value.is_some() {
        return Err(Diagnostic::error(
            codes::EXTRA_TOKENS,
            format!("{noun} `{name}` has two DC values"),
        )
        .at(cx.span(t.lo, v.hi))
        .label("second DC value")
        .help("give the DC value once: V1 a 0 DC 5"));
    }
    el.value = Some(cx.value(v, "a source value")?);
    Ok(j + 1)
}

/// The waveform of `kind` whose keyword is `rest[i]`, as the source's only
/// one; returns the index after it.
fn waveform(
    cx: &CardCtx,
    el: &mut Element,
    rest: &[Tok],
    i: usize,
    kind: WaveKind,
    noun: &str,
) -> Result<usize, Diagnostic> {
    if let Some(prev) = &el.wave {
        return Err(Diagnostic::error(
            codes::EXTRA_TOKENS,
            format!("{noun} `{}` has two waveforms", el.name.text),
        )
        .at(cx.tspan(&rest[i]))
        .label(format!(
            "already has {}",
            prev.kind.keyword().to_ascii_uppercase()
        ))
        .help("a source has one transient waveform"));
    }
    let (spec, next) = wave(cx, kind, rest, i)?;
    el.wave = Some(spec);
    Ok(next)
}

/// A waveform starting at `rest[i]` (its keyword); returns it and the
/// index after it.
fn wave(
    cx: &CardCtx,
    kind: WaveKind,
    rest: &[Tok],
    i: usize,
) -> Result<(WaveSpec, usize), Diagnostic> {
    let kw_tok = &rest[i];
    let mut j = i + 1;
    let paren = is_at(rest, j, &TokKind::LParen);
    if paren {
        j += 1;
    }
    let mut r = WaveRead {
        cx,
        rest,
        kind,
        j,
        last_hi: rest[j - 1].hi,
        args: Vec::new(),
        params: Vec::new(),
    };
    r.arguments(kw_tok, paren)?;
    if kind == WaveKind::Pwl {
        r.trailing_params()?;
    }
    let span = cx.span(kw_tok.lo, r.last_hi);
    check_arity(kind, r.args.len(), span)?;
    Ok((
        WaveSpec {
            kind,
            args: r.args,
            params: r.params,
            span,
        },
        r.j,
    ))
}

/// A waveform being read: its arguments and `r=`/`td=` parameters so far,
/// the index of the next token and where the waveform's text ends.
struct WaveRead<'a, 'c> {
    cx: &'a CardCtx<'c>,
    rest: &'a [Tok],
    kind: WaveKind,
    j: usize,
    last_hi: usize,
    args: Vec<SExpr>,
    params: Vec<Param>,
}

impl WaveRead<'_, '_> {
    /// The arguments, to the closing parenthesis (`paren`) or, without
    /// parentheses, to the next keyword of the card; PWL's `r=` and `td=`
    /// may stand among them.
    fn arguments(&mut self, kw_tok: &Tok, paren: bool) -> Result<(), Diagnostic> {
        let (cx, rest, kind) = (self.cx, self.rest, self.kind);
        let upper = kind.keyword().to_ascii_uppercase();
        loop {
            let j = self.j;
            let Some(t) = rest.get(j) else {
                if paren {
                    return Err(
                        Diagnostic::error(codes::LEX, format!("unclosed `(` in {upper}"))
                            .at(cx.span(kw_tok.lo, self.last_hi))
                            .help(format!("close the argument list: {upper}(…)")),
                    );
                }
                return Ok(());
            };
            match &t.kind {
                TokKind::Comma => {
                    self.j += 1;
                    continue;
                }
                TokKind::RParen if paren => {
                    self.last_hi = t.hi;
                    self.j += 1;
                    return Ok(());
                }
                _ => {}
            }
            // r= and td= (PWL), inside or after the parentheses.
            if let (Some(w), true) = (t.word(), is_at(rest, j + 1, &TokKind::Eq)) {
                let lw = w.to_ascii_lowercase();
                if kind == WaveKind::Pwl && matches!(lw.as_str(), "r" | "td") {
                    let Some(v) = rest.get(j + 2) else {
                        return Err(Diagnostic::error(
                            codes::BAD_PARAM,
                            format!("`{lw}=` has no value"),
                        )
                        .at(cx.span(t.lo, rest[j + 1].hi))
                        .help("write PWL(0 0 1m 1) r=0 td=1m"));
                    };
                    self.param(t, v)?;
                    continue;
                }
                if paren {
                    return Err(Diagnostic::error(
                        codes::BAD_PARAM,
                        format!("`{lw}=` is not a parameter of {upper}"),
                    )
                    .at(cx.tspan(t))
                    .help(if kind == WaveKind::Pwl {
                        "PWL takes (time, value) pairs and r=, td="
                    } else {
                        "the arguments are positional values"
                    }));
                }
                return Ok(()); // the next keyword of the card (dc=, ac=)
            }
            if !paren {
                // Without parentheses the arguments run to the next keyword.
                let is_arg = match &t.kind {
                    TokKind::Word(w) => lex::number_prefix(w).is_some() || !is_source_keyword(w),
                    TokKind::Expr { .. } => true,
                    _ => false,
                };
                if !is_arg {
                    return Ok(());
                }
            }
            self.args.push(wave_value(cx, t)?);
            self.last_hi = t.hi;
            self.j += 1;
        }
    }

    /// PWL: `r=` / `td=` after the parentheses.
    fn trailing_params(&mut self) -> Result<(), Diagnostic> {
        let rest = self.rest;
        while self.j < rest.len() {
            let j = self.j;
            let (Some(t), Some(eq), Some(v)) = (rest.get(j), rest.get(j + 1), rest.get(j + 2))
            else {
                break;
            };
            let lw = t.word().map(str::to_ascii_lowercase);
            if eq.kind != TokKind::Eq || !matches!(lw.as_deref(), Some("r" | "td")) {
                break;
            }
            self.param(t, v)?;
        }
        Ok(())
    }

    /// The parameter `t = v` (at `self.j`).
    fn param(&mut self, t: &Tok, v: &Tok) -> Result<(), Diagnostic> {
        self.params.push(Param {
            name: self.cx.name(t).unwrap(),
            value: wave_value(self.cx, v)?,
        });
        self.last_hi = v.hi;
        self.j += 3;
        Ok(())
    }
}

/// Checks the number of arguments of a waveform of `kind` (PWL: pairs).
fn check_arity(kind: WaveKind, n: usize, span: crate::source::Span) -> Result<(), Diagnostic> {
    let upper = kind.keyword().to_ascii_uppercase();
    let (min, max, usage) = match kind {
        WaveKind::Pulse => (2, 8, "PULSE(v1 v2 [td [tr [tf [pw [per [np]]]]]])"),
        WaveKind::Sin => (2, 6, "SIN(vo va [freq [td [theta [phase]]]])"),
        WaveKind::Exp => (2, 6, "EXP(v1 v2 [td1 [tau1 [td2 [tau2]]]])"),
        WaveKind::Pwl => (2, usize::MAX, "PWL(t1 v1 t2 v2 …) [r=time] [td=delay]"),
    };
    if (min..=max).contains(&n) && !(kind == WaveKind::Pwl && n % 2 == 1) {
        return Ok(());
    }
    let what = if kind == WaveKind::Pwl && n >= 2 {
        format!("{upper} has an odd number of values ({n})")
    } else {
        format!(
            "{upper} takes {} arguments, found {n}",
            if max == usize::MAX {
                format!("at least {min}")
            } else {
                format!("{min} to {max}")
            },
        )
    };
    Err(Diagnostic::error(codes::BAD_VALUE, what)
        .at(span)
        .label("here")
        .help(format!("write {usage}")))
}

/// A waveform argument: a number, `{expr}`, `'expr'` or a bare
/// parameter name (ngspice accepts `PWL(0 0 t 1)`).
fn wave_value(cx: &CardCtx, t: &Tok) -> Result<SExpr, Diagnostic> {
    cx.value_or_name(t, "a waveform value")
}

/// Words that start another part of a source card.
fn is_source_keyword(w: &str) -> bool {
    matches!(
        w.to_ascii_lowercase().as_str(),
        "dc" | "ac"
            | "pulse"
            | "sin"
            | "exp"
            | "pwl"
            | "sffm"
            | "am"
            | "trnoise"
            | "trrandom"
            | "r"
            | "td"
    )
}
