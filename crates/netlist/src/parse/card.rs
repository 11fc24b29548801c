//! The shared pieces of every card: spans, names, values (`4.7k`,
//! `{expr}`, `'expr'`), `key=value` parameter lists and node lists. The
//! element and directive parsers are written in terms of these.

use super::codes;
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::expr::{self, ExprError, ExprKind};
use crate::lex::{self, Card, LexError, Tok, TokKind};
use crate::source::Span;

/// One card being parsed: turns card offsets into spans and tokens into
/// names, values and parameters.
pub(super) struct CardCtx<'c> {
    pub(super) card: &'c Card,
}

impl<'c> CardCtx<'c> {
    pub(super) fn span(&self, lo: usize, hi: usize) -> Span {
        self.card.span(lo, hi)
    }
    pub(super) fn tspan(&self, t: &Tok) -> Span {
        self.card.span(t.lo, t.hi)
    }

    /// The card's tokens from byte `after` on.
    pub(super) fn tokens(&self, after: usize) -> Result<Vec<Tok>, Diagnostic> {
        lex::tokens(&self.card.text, after).map_err(|e| self.lex_err(e))
    }

    /// The card's tokens and its leading name (an element's or an
    /// instance's); `what` describes the name in the error.
    pub(super) fn leading_name(&self, what: &str) -> Result<(Vec<Tok>, Name), Diagnostic> {
        let toks = self.tokens(0)?;
        let name = self.name(&toks[0]).ok_or_else(|| {
            Diagnostic::error(codes::BAD_VALUE, format!("expected {what}")).at(self.tspan(&toks[0]))
        })?;
        Ok((toks, name))
    }

    /// Converts a parsed card-offset expression into a spanned one.
    pub(super) fn sexpr(&self, e: &expr::Expr) -> SExpr {
        let span = self.span(e.lo, e.hi);
        let kind = match &e.kind {
            ExprKind::Num(v) => SExprKind::Num(*v),
            ExprKind::Ident(s) => SExprKind::Ident(s.clone()),
            ExprKind::Voltage {
                pos,
                neg,
                pos_at,
                neg_at,
            } => SExprKind::Voltage {
                pos: Name {
                    text: pos.clone(),
                    span: self.span(pos_at.0, pos_at.1),
                },
                neg: neg.as_ref().map(|n| Name {
                    text: n.clone(),
                    span: neg_at.map(|(a, b)| self.span(a, b)).unwrap_or(span),
                }),
            },
            ExprKind::Current(d) => SExprKind::Current(d.clone()),
            ExprKind::Unary(u, a) => SExprKind::Unary(*u, Box::new(self.sexpr(a))),
            ExprKind::Binary(o, a, b) => {
                SExprKind::Binary(*o, Box::new(self.sexpr(a)), Box::new(self.sexpr(b)))
            }
            ExprKind::Ternary(a, b, c) => SExprKind::Ternary(
                Box::new(self.sexpr(a)),
                Box::new(self.sexpr(b)),
                Box::new(self.sexpr(c)),
            ),
            ExprKind::Call(n, args) => {
                SExprKind::Call(n.clone(), args.iter().map(|a| self.sexpr(a)).collect())
            }
        };
        SExpr { kind, span }
    }

    pub(super) fn expr_err(&self, e: ExprError) -> Diagnostic {
        let mut d = Diagnostic::error(
            codes::EXPR_SYNTAX,
            format!("syntax error in expression: {}", e.msg),
        )
        .at(self.span(e.lo, e.hi))
        .label(e.msg.clone());
        if let Some(h) = e.help {
            d = d.help(h);
        }
        d
    }

    pub(super) fn lex_err(&self, e: LexError) -> Diagnostic {
        let mut d = Diagnostic::error(codes::LEX, e.msg.clone())
            .at(self.span(e.lo, e.hi))
            .label(e.msg);
        if let Some(h) = e.help {
            d = d.help(h);
        }
        d
    }

    pub(super) fn name(&self, t: &Tok) -> Option<Name> {
        t.word().map(|w| Name {
            text: w.to_ascii_lowercase(),
            span: self.tspan(t),
        })
    }

    /// A value token: a number word, `{expr}` or `'expr'`.
    pub(super) fn value(&self, t: &Tok, what: &str) -> Result<SExpr, Diagnostic> {
        match &t.kind {
            TokKind::Word(w) => match lex::spice_number(w) {
                Some(v) if v.is_finite() => Ok(SExpr::num(v, self.tspan(t))),
                Some(_) => Err(Diagnostic::error(codes::BAD_VALUE, format!("{what} `{w}` is not a finite number"))
                    .at(self.tspan(t))
                    .label("overflows to infinity")
                    .help("use a value within ±1.8e308")),
                None if lex::number_prefix(w).is_some() => Err(Diagnostic::error(codes::BAD_VALUE, format!("expected {what}, found the malformed number `{w}`"))
                    .at(self.tspan(t))
                    .label("not a number")
                    .help("numbers are digits with an optional exponent, one scale suffix and unit letters: 4.7k, 1e-3, 2meg, 10uF")),
                None => Err(Diagnostic::error(codes::BAD_VALUE, format!("expected {what}, found `{w}`"))
                    .at(self.tspan(t))
                    .label("not a number")
                    .help(format!(
                        "numbers look like 4.7k, 1e-3 or 2meg; a parameter must be written in braces: {{{w}}}"
                    ))),
            },
            TokKind::Expr { text, inner } => expr::parse(text, *inner)
                .map(|e| self.sexpr(&e))
                .map_err(|e| self.expr_err(e)),
            TokKind::Str(s) => Err(Diagnostic::error(codes::BAD_VALUE, format!("expected {what}, found the string \"{s}\""))
                .at(self.tspan(t))
                .help("remove the double quotes; expressions go in braces {...}")),
            _ => Err(Diagnostic::error(codes::BAD_VALUE, format!("expected {what}"))
                .at(self.tspan(t))
                .label("here")),
        }
    }

    /// A value that may also be a bare parameter name or expression word
    /// (`r=rr`, as ngspice's subcircuit parameters allow).
    pub(super) fn value_or_name(&self, t: &Tok, what: &str) -> Result<SExpr, Diagnostic> {
        if let TokKind::Word(w) = &t.kind {
            if lex::number_prefix(w).is_none()
                && w.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
            {
                return expr::parse(w, t.lo)
                    .map(|e| self.sexpr(&e))
                    .map_err(|e| self.expr_err(e));
            }
        }
        self.value(t, what)
    }

    /// `key=value` pairs from `toks`; parentheses and commas are separators.
    pub(super) fn params(&self, toks: &[Tok], what: &str) -> Result<Vec<Param>, Diagnostic> {
        self.params_with(toks, what, false)
    }

    pub(super) fn params_with(
        &self,
        toks: &[Tok],
        what: &str,
        names: bool,
    ) -> Result<Vec<Param>, Diagnostic> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < toks.len() {
            let t = &toks[i];
            match &t.kind {
                TokKind::LParen | TokKind::RParen | TokKind::Comma => {
                    i += 1;
                    continue;
                }
                TokKind::Word(_) => {}
                _ => {
                    return Err(Diagnostic::error(
                        codes::BAD_PARAM,
                        format!("expected a {what} parameter name"),
                    )
                    .at(self.tspan(t))
                    .help("parameters are written name=value"))
                }
            }
            let name = self.name(t).expect("word");
            if !is_at(toks, i + 1, &TokKind::Eq) {
                return Err(Diagnostic::error(
                    codes::BAD_PARAM,
                    format!("`{}` is not of the form name=value", name.text),
                )
                .at(name.span)
                .label("expected `=` after this")
                .help("parameters are written name=value, e.g. w=2"));
            }
            let Some(vt) = toks.get(i + 2) else {
                return Err(Diagnostic::error(
                    codes::BAD_PARAM,
                    format!("parameter `{}` has no value", name.text),
                )
                .at(self.span(t.lo, toks[i + 1].hi))
                .help("write a value after `=`"));
            };
            let what = format!("a value for `{}`", name.text);
            let value = if names {
                self.value_or_name(vt, &what)?
            } else {
                self.value(vt, &what)?
            };
            out.push(Param { name, value });
            i += 3;
        }
        Ok(out)
    }
}

/// Words up to `params:` or the first `name=value`, then the parameters.
pub(super) fn nodes_then_params(
    cx: &CardCtx,
    toks: &[Tok],
    what: &str,
) -> Result<(Vec<Name>, Vec<Param>), Diagnostic> {
    let mut words = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if is_at(toks, i + 1, &TokKind::Eq) {
            break;
        }
        let Some(w) = t.word() else {
            return Err(Diagnostic::error(
                codes::BAD_VALUE,
                format!("expected a node name or params: in a {what} card"),
            )
            .at(cx.tspan(t))
            .help("parameters are written params: name=value"));
        };
        if w.eq_ignore_ascii_case("params:") {
            i += 1;
            break;
        }
        words.push(cx.name(t).unwrap());
        i += 1;
    }
    let params = cx.params_with(&toks[i..], what, true)?;
    Ok((words, params))
}

/// Whether `toks[i]` exists and is of `kind`.
pub(super) fn is_at(toks: &[Tok], i: usize, kind: &TokKind) -> bool {
    toks.get(i).map(|t| &t.kind) == Some(kind)
}
