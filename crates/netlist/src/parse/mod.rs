//! Cards → [`Deck`]. Reads `.include`d files, checks each card's syntax and
//! reports every problem with its span. Names are resolved later (in the
//! model crate's elaboration).

use crate::ast::*;
use crate::diag::Diagnostic;
use crate::expr::{self, ExprError, ExprKind};
use crate::lex::{self, Card, LexError, Tok, TokKind};
use crate::source::{FileId, SourceMap, Span};
use std::path::{Path, PathBuf};

/// Error codes of the parser (see `docs/netlist.md`).
pub mod codes {
    pub const READ: &str = "E0001";
    pub const INCLUDE_CYCLE: &str = "E0002";
    pub const INCLUDE_MISSING: &str = "E0003";
    pub const INCLUDE_DEPTH: &str = "E0004";
    pub const LEX: &str = "E0101";
    pub const EXPR_SYNTAX: &str = "E0102";
    pub const BAD_VALUE: &str = "E0103";
    pub const MISSING_FIELD: &str = "E0104";
    pub const UNSUPPORTED_ELEMENT: &str = "E0105";
    pub const UNKNOWN_DIRECTIVE: &str = "E0106";
    pub const UNSUPPORTED_SOURCE: &str = "E0107";
    pub const ORPHAN_CONTINUATION: &str = "E0108";
    pub const BAD_PARAM: &str = "E0109";
    pub const EXTRA_TOKENS: &str = "E0110";
    pub const UNSUPPORTED_DIRECTIVE: &str = "E0111";
    pub const SUBCKT: &str = "E0141";
    pub const TOO_MANY_ERRORS: &str = "E0199";
    pub const IGNORED: &str = "W0101";
    pub const TITLE_LIKE_CARD: &str = "W0141";
}

/// The maximum `.include` nesting depth.
pub const MAX_INCLUDE_DEPTH: usize = 32;
/// Parsing stops after this many errors.
pub const MAX_ERRORS: usize = 50;

/// Result of parsing: the deck (possibly partial), the loaded sources and all
/// diagnostics (errors and warnings).
#[derive(Debug, Clone)]
pub struct Parsed {
    pub deck: Deck,
    pub sources: SourceMap,
    pub diagnostics: Vec<Diagnostic>,
}

impl Parsed {
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.is_error())
    }
}

/// Parses a deck from a file on disk.
pub fn parse_file(path: &Path) -> Parsed {
    let name = path.display().to_string();
    match crate::source::read_source(path, crate::source::MAX_SOURCE_BYTES) {
        Ok(text) => {
            let canon = std::fs::canonicalize(path).ok();
            let base = path.parent().map(Path::to_path_buf);
            parse_source(name, canon, text, base)
        }
        Err(e) => {
            let mut sources = SourceMap::new();
            let fid = sources.add(name.clone(), None, String::new());
            Parsed {
                deck: Deck {
                    title: String::new(),
                    title_span: Span::new(fid, 0, 0),
                    items: vec![],
                    broken: Broken::default(),
                    instances: Vec::new(),
                },
                sources,
                diagnostics: vec![Diagnostic::error(
                    codes::READ,
                    format!("cannot read `{name}`: {e}"),
                )
                .help(match e {
                    crate::source::ReadError::Io(_) => {
                        "check the path; the netlist is the last argument"
                    }
                    _ => e.help(),
                })],
            }
        }
    }
}

/// Parses a deck held in memory; `.include` paths are resolved against
/// `base_dir` (or the working directory).
pub fn parse_str(name: &str, text: &str, base_dir: Option<&Path>) -> Parsed {
    parse_source(
        name.to_string(),
        None,
        text.to_string(),
        base_dir.map(Path::to_path_buf),
    )
}

fn parse_source(
    name: String,
    canon: Option<PathBuf>,
    text: String,
    base: Option<PathBuf>,
) -> Parsed {
    let mut p = Parser {
        sources: SourceMap::new(),
        diags: Vec::new(),
        items: Vec::new(),
        stack: Vec::new(),
        ended: false,
        errors: 0,
        title_override: None,
        broken: Broken::default(),
        open: Vec::new(),
    };
    let fid = p.sources.add(name, canon.clone(), text);
    let text = p.sources.file(fid).text.clone();
    let (title, cards) = lex::cards(fid, &text, true);
    let (title, title_span) = title.unwrap_or_else(|| (String::new(), Span::new(fid, 0, 0)));
    if looks_like_card(&title) {
        p.error(
            Diagnostic::warning(
                codes::TITLE_LIKE_CARD,
                "the first line looks like a card, but it is the title",
            )
            .at(title_span)
            .label("read as the title, not as a card")
            .note("SPICE always reads the first line of a deck as its title")
            .help("put a title line before it"),
        );
    }
    if let Some(c) = canon {
        p.stack.push(c);
    }
    p.run(cards, base.as_deref(), 0);
    while let Some(def) = p.open.pop() {
        p.error(
            Diagnostic::error(
                codes::SUBCKT,
                format!("`.subckt {}` has no `.ends`", def.name.text),
            )
            .at(def.span)
            .label("opened here")
            .help("close the definition with .ends"),
        );
    }
    let mut items = std::mem::take(&mut p.items);
    let instances = crate::subckt::flatten(&mut items, &p.sources, &mut p.diags);
    p.items = items;
    let mut title = title;
    // `.title` overrides the first line.
    if let Some(t) = p.title_override.take() {
        title = t;
    }
    Parsed {
        deck: Deck {
            title,
            title_span,
            items: p.items,
            broken: p.broken,
            instances,
        },
        sources: p.sources,
        diagnostics: p.diags,
    }
}

struct Parser {
    sources: SourceMap,
    diags: Vec<Diagnostic>,
    items: Vec<Item>,
    stack: Vec<PathBuf>,
    ended: bool,
    errors: usize,
    /// Set by `.title`.
    title_override: Option<String>,
    broken: Broken,
    /// `.subckt` definitions being read (innermost last).
    open: Vec<SubcktDef>,
}

struct CardCtx<'c> {
    card: &'c Card,
}

impl<'c> CardCtx<'c> {
    fn span(&self, lo: usize, hi: usize) -> Span {
        self.card.span(lo, hi)
    }
    fn tspan(&self, t: &Tok) -> Span {
        self.card.span(t.lo, t.hi)
    }

    /// Converts a parsed card-offset expression into a spanned one.
    fn sexpr(&self, e: &expr::Expr) -> SExpr {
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

    fn expr_err(&self, e: ExprError) -> Diagnostic {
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

    fn lex_err(&self, e: LexError) -> Diagnostic {
        let mut d = Diagnostic::error(codes::LEX, e.msg.clone())
            .at(self.span(e.lo, e.hi))
            .label(e.msg);
        if let Some(h) = e.help {
            d = d.help(h);
        }
        d
    }

    fn name(&self, t: &Tok) -> Option<Name> {
        t.word().map(|w| Name {
            text: w.to_ascii_lowercase(),
            span: self.tspan(t),
        })
    }

    /// A value token: a number word, `{expr}` or `'expr'`.
    fn value(&self, t: &Tok, what: &str) -> Result<SExpr, Diagnostic> {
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
    fn value_or_name(&self, t: &Tok, what: &str) -> Result<SExpr, Diagnostic> {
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
    fn params(&self, toks: &[Tok], what: &str) -> Result<Vec<Param>, Diagnostic> {
        self.params_with(toks, what, false)
    }

    fn params_with(&self, toks: &[Tok], what: &str, names: bool) -> Result<Vec<Param>, Diagnostic> {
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
            if toks.get(i + 1).map(|t| &t.kind) != Some(&TokKind::Eq) {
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

impl Parser {
    fn error(&mut self, d: Diagnostic) {
        if d.is_error() {
            self.errors += 1;
            if self.errors == MAX_ERRORS {
                self.diags.push(Diagnostic::error(
                    codes::TOO_MANY_ERRORS,
                    format!("too many errors ({MAX_ERRORS}); stopping"),
                ));
                self.ended = true;
                return;
            }
            if self.errors > MAX_ERRORS {
                return;
            }
        }
        self.diags.push(d);
    }

    fn run(&mut self, cards: Vec<Card>, base: Option<&Path>, depth: usize) {
        let mut in_control: Option<Span> = None;
        for card in &cards {
            if self.ended {
                return;
            }
            let cx = CardCtx { card };
            let text = card.text.as_str();
            let lower = text.to_ascii_lowercase();
            if let Some(start) = in_control {
                if lower.starts_with(".endc") {
                    self.error(
                        Diagnostic::warning(codes::IGNORED, "ngspice `.control` block ignored")
                            .at(start)
                            .note("sncircuit runs the analyses named on its command line and in .op/.dc/.tran cards"),
                    );
                    in_control = None;
                }
                continue;
            }
            if text.starts_with('+') {
                self.error(
                    Diagnostic::error(
                        codes::ORPHAN_CONTINUATION,
                        "continuation line with nothing to continue",
                    )
                    .at(card.span(0, 1))
                    .label("`+` continues the previous card")
                    .help("remove the `+` or put the card it continues before it"),
                );
                continue;
            }
            if lower.starts_with(".control") {
                in_control = Some(card.span(0, 8));
                continue;
            }
            if let Some(rest) = lower.strip_prefix('.') {
                let word_len = rest
                    .find(|c: char| c.is_whitespace() || c == '(')
                    .unwrap_or(rest.len());
                let dir = &rest[..word_len];
                let after = 1 + word_len;
                match dir {
                    "end" => {
                        self.ended = depth == 0;
                        return;
                    }
                    "include" | "inc" => self.include(&cx, after, base, depth, None),
                    "lib" => self.lib(&cx, after, base, depth),
                    "endl" => {}
                    _ => match self.directive(&cx, dir, after) {
                        Ok(Some(item)) => self.push_item(item),
                        Ok(None) => {}
                        Err(d) => {
                            if d.is_error() {
                                self.record_broken_directive(dir, &text[after..]);
                            }
                            self.error(d)
                        }
                    },
                }
                continue;
            }
            if lower.starts_with('x') {
                match parse_instance(&cx) {
                    Ok(x) => self.push_item(Item::Instance(x)),
                    Err(d) => {
                        self.record_broken_element(&lower);
                        self.error(d)
                    }
                }
                continue;
            }
            match self.element(&cx) {
                Ok(e) => self.push_item(Item::Element(e)),
                Err(d) => {
                    self.record_broken_element(&lower);
                    self.error(d)
                }
            }
        }
        if let Some(start) = in_control {
            self.error(
                Diagnostic::warning(codes::IGNORED, "unterminated `.control` block ignored")
                    .at(start)
                    .help("close it with .endc"),
            );
        }
    }

    /// Remembers what a `.param`, `.func` or `.model` card that failed to
    /// parse defines (a best-effort scan of its text).
    fn record_broken_directive(&mut self, dir: &str, rest: &str) {
        let is_name = |w: &str| {
            w.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
                && w.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        };
        match dir {
            "model" | "func" => {
                let w = rest
                    .split(|c: char| c.is_whitespace() || c == '(')
                    .find(|w| !w.is_empty())
                    .unwrap_or("");
                if is_name(w) {
                    self.broken.names.push(w.to_ascii_lowercase());
                }
            }
            "param" => {
                // Every `name =` on the card.
                let b = rest.as_bytes();
                for (i, _) in rest.match_indices('=') {
                    if b.get(i + 1) == Some(&b'=')
                        || (i > 0 && matches!(b[i - 1], b'=' | b'!' | b'<' | b'>'))
                    {
                        continue;
                    }
                    let before = rest[..i].trim_end();
                    let start = before
                        .char_indices()
                        .rev()
                        .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_'))
                        .map_or(0, |(k, c)| k + c.len_utf8());
                    let w = &before[start..];
                    if is_name(w) {
                        self.broken.names.push(w.to_ascii_lowercase());
                    }
                }
            }
            _ => {}
        }
    }

    /// Remembers the name and nodes of an element card that failed to parse.
    fn record_broken_element(&mut self, lower: &str) {
        let mut words = lower.split_whitespace();
        if let Some(name) = words.next() {
            self.broken.names.push(name.to_string());
        }
        for w in words.take(2) {
            if w.chars()
                .all(|c| !matches!(c, '=' | '{' | '}' | '(' | ')' | '\'' | '"' | ','))
            {
                self.broken.nodes.push(w.to_string());
            }
        }
    }

    /// `.save v(a) v(b)…`, `.print tran v(a)…`: the node voltages become
    /// the default output columns. Currents (`i(…)`), `all` and other
    /// output variables are ignored with a warning.
    fn save(&mut self, cx: &CardCtx, dir: &str, after: usize) -> Result<Option<Item>, Diagnostic> {
        let toks = lex::tokens(&cx.card.text, after).map_err(|e| cx.lex_err(e))?;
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
            if w.as_deref() == Some("v")
                && toks.get(i + 1).map(|t| &t.kind) == Some(&TokKind::LParen)
            {
                if let (Some(n), Some(close)) = (toks.get(i + 2), toks.get(i + 3)) {
                    if close.kind == TokKind::RParen && n.word().is_some() {
                        names.push(cx.name(n).unwrap());
                        i += 4;
                        continue;
                    }
                }
            }
            // Anything else: skip one output variable (a word and its parentheses).
            let start = t.lo;
            let mut end = t.hi;
            i += 1;
            if toks.get(i).map(|t| &t.kind) == Some(&TokKind::LParen) {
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
                .note("sncircuit's output columns are node voltages v(node); branch currents and `all` are not written"),
            );
        }
        Ok((!names.is_empty()).then_some(Item::Save(names)))
    }

    /// `.meas tran NAME find V(x) at=T | when V(x)=V [rise|fall|cross=N]
    /// [td=T] | avg|min|max|pp|rms|integ V(x) [from=T] [to=T] | trig COND
    /// targ COND`.
    fn meas(&mut self, cx: &CardCtx, after: usize) -> Result<Option<Item>, Diagnostic> {
        let toks = lex::tokens(&cx.card.text, after).map_err(|e| cx.lex_err(e))?;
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
        let kind = match kw.as_str() {
            "find" => {
                let probe = meas_probe(cx, &toks, &mut i)?;
                let kv = meas_keys(cx, &toks, &mut i)?;
                let Some(at) = kv.iter().find(|(k, _)| k == "at").map(|(_, v)| v.clone()) else {
                    return Err(Diagnostic::error(codes::MISSING_FIELD, "`find` needs at=TIME")
                        .at(cx.card.full_span())
                        .help("write .meas tran v1ms find V(out) at=1m (find … when … is not supported)"));
                };
                MeasKind::FindAt { probe, at }
            }
            "when" => MeasKind::When(meas_cond(cx, &toks, &mut i)?),
            "avg" | "min" | "max" | "pp" | "rms" | "integ" | "integral" => {
                let stat = match kw.as_str() {
                    "avg" => MeasStat::Avg,
                    "min" => MeasStat::Min,
                    "max" => MeasStat::Max,
                    "pp" => MeasStat::Pp,
                    "rms" => MeasStat::Rms,
                    _ => MeasStat::Integ,
                };
                let probe = meas_probe(cx, &toks, &mut i)?;
                let kv = meas_keys(cx, &toks, &mut i)?;
                let get = |k: &str| kv.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
                MeasKind::Stat {
                    stat,
                    probe,
                    from: get("from"),
                    to: get("to"),
                }
            }
            "trig" => {
                let trig = meas_cond(cx, &toks, &mut i)?;
                if !toks
                    .get(i)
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
                i += 1;
                let targ = meas_cond(cx, &toks, &mut i)?;
                MeasKind::TrigTarg {
                    trig: Box::new(trig),
                    targ: Box::new(targ),
                }
            }
            _ => return Err(Diagnostic::error(
                codes::BAD_VALUE,
                format!("`.meas` form `{kw}` is not supported"),
            )
            .at(cx.tspan(kt))
            .help(
                "sncircuit measures: find … at=, when, avg, min, max, pp, rms, integ, trig … targ",
            )),
        };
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

    /// Adds an item to the innermost open `.subckt`, or to the deck.
    fn push_item(&mut self, item: Item) {
        match self.open.last_mut() {
            Some(def) => def.items.push(item),
            None => self.items.push(item),
        }
    }

    /// `.lib FILE SECTION` reads only that section of FILE; `.lib SECTION`
    /// (one word) opens a section inside a library file, whose cards are
    /// read when they are reached (a deck read from the top reads every
    /// section, as `.include` would); `.endl` closes it.
    fn lib(&mut self, cx: &CardCtx, after: usize, base: Option<&Path>, depth: usize) {
        let toks = match lex::tokens(&cx.card.text, after) {
            Ok(t) => t,
            Err(e) => return self.error(cx.lex_err(e)),
        };
        match toks.as_slice() {
            [_] => {} // a section header met while reading a file whole
            [file, section] => {
                let Some(sec) = section.word() else {
                    return self.error(
                        Diagnostic::error(codes::BAD_VALUE, "expected a library section name")
                            .at(cx.tspan(section))
                            .help("write .lib \"models.lib\" tt"),
                    );
                };
                let sec = sec.to_ascii_lowercase();
                self.include_tokens(
                    cx,
                    std::slice::from_ref(file),
                    base,
                    depth,
                    Some((sec, cx.tspan(section))),
                )
            }
            _ => self.error(
                Diagnostic::error(codes::MISSING_FIELD, "`.lib` needs a file and a section")
                    .at(cx.card.full_span())
                    .help("write .lib \"models.lib\" tt"),
            ),
        }
    }

    fn include(
        &mut self,
        cx: &CardCtx,
        after: usize,
        base: Option<&Path>,
        depth: usize,
        section: Option<(String, Span)>,
    ) {
        let toks = match lex::tokens(&cx.card.text, after) {
            Ok(t) => t,
            Err(e) => return self.error(cx.lex_err(e)),
        };
        self.include_tokens(cx, &toks, base, depth, section)
    }

    fn include_tokens(
        &mut self,
        cx: &CardCtx,
        toks: &[Tok],
        base: Option<&Path>,
        depth: usize,
        section: Option<(String, Span)>,
    ) {
        let (path_text, span) = match toks {
            [t] => match &t.kind {
                TokKind::Word(w) => (w.clone(), cx.tspan(t)),
                TokKind::Str(s) => (s.clone(), cx.tspan(t)),
                TokKind::Expr { text, .. } => (text.clone(), cx.tspan(t)),
                _ => {
                    return self.error(
                        Diagnostic::error(codes::MISSING_FIELD, "`.include` needs a file name")
                            .at(cx.card.full_span())
                            .help("write .include \"file.cir\""),
                    )
                }
            },
            [] => {
                return self.error(
                    Diagnostic::error(codes::MISSING_FIELD, "`.include` needs a file name")
                        .at(cx.card.full_span())
                        .help("write .include \"file.cir\""),
                )
            }
            [_, extra, ..] => {
                return self.error(
                    Diagnostic::error(
                        codes::EXTRA_TOKENS,
                        "`.include` takes exactly one file name",
                    )
                    .at(cx.tspan(extra))
                    .help("quote a path that contains blanks: .include \"my file.cir\""),
                )
            }
        };
        if depth + 1 > MAX_INCLUDE_DEPTH {
            return self.error(
                Diagnostic::error(
                    codes::INCLUDE_DEPTH,
                    format!("`.include` nested deeper than {MAX_INCLUDE_DEPTH} files"),
                )
                .at(span),
            );
        }
        let rel = PathBuf::from(&path_text);
        let full = if rel.is_absolute() {
            rel
        } else {
            base.map(|b| b.join(&rel)).unwrap_or(rel)
        };
        let canon = match std::fs::canonicalize(&full) {
            Ok(c) => c,
            Err(e) => {
                return self.error(
                    Diagnostic::error(
                        codes::INCLUDE_MISSING,
                        format!("cannot open included file `{}`: {e}", full.display()),
                    )
                    .at(span)
                    .label("included here")
                    .help("include paths are relative to the file that includes them"),
                )
            }
        };
        // A library section is its own unit: a section may read another
        // section of the same file (common in PDK libraries).
        let key = match &section {
            Some((sec, _)) => PathBuf::from(format!("{}#{sec}", canon.display())),
            None => canon.clone(),
        };
        if let Some(pos) = self.stack.iter().position(|p| *p == key) {
            let chain: Vec<String> = self.stack[pos..]
                .iter()
                .chain(std::iter::once(&key))
                .map(|p| p.display().to_string())
                .collect();
            return self.error(
                Diagnostic::error(
                    codes::INCLUDE_CYCLE,
                    format!("`.include` cycle: `{}` includes itself", full.display()),
                )
                .at(span)
                .label("this include closes the cycle")
                .note(format!("chain: {}", chain.join(" -> ")))
                .help("remove one of the .include cards of the cycle"),
            );
        }
        let budget = crate::source::MAX_SOURCE_BYTES.saturating_sub(self.sources.total_bytes());
        let text = match crate::source::read_source(&canon, budget) {
            Ok(t) => t,
            Err(e) => {
                let d = Diagnostic::error(
                    codes::INCLUDE_MISSING,
                    format!("cannot read included file `{}`: {e}", full.display()),
                )
                .at(span);
                return self.error(match e {
                    crate::source::ReadError::Io(_) => d,
                    _ => d.help(e.help()),
                });
            }
        };
        let fid: FileId = self
            .sources
            .add(full.display().to_string(), Some(canon.clone()), text);
        let text = self.sources.file(fid).text.clone();
        let (_, mut cards) = lex::cards(fid, &text, false);
        if let Some((sec, sec_span)) = section {
            match lib_section(&cards, &sec) {
                Some(r) => cards = cards.drain(r).collect(),
                None => {
                    let names = lib_sections(&cards);
                    let known: Vec<&str> = names.iter().map(String::as_str).collect();
                    let d = Diagnostic::error(
                        codes::INCLUDE_MISSING,
                        format!("library `{}` has no section `{sec}`", full.display()),
                    )
                    .at(sec_span)
                    .label("no `.lib` section of this name");
                    return self.error(match suggest(&sec, &known) {
                        Some(s) => d.help(format!("did you mean `{s}`?")),
                        None if known.is_empty() => {
                            d.help("the file defines no `.lib NAME` … `.endl` section")
                        }
                        None => d.help(format!("its sections: {}", known.join(", "))),
                    });
                }
            }
        }
        self.stack.push(key);
        let inc_base = canon.parent().map(Path::to_path_buf);
        self.run(cards, inc_base.as_deref(), depth + 1);
        self.stack.pop();
    }

    fn directive(
        &mut self,
        cx: &CardCtx,
        dir: &str,
        after: usize,
    ) -> Result<Option<Item>, Diagnostic> {
        let card = cx.card;
        let dspan = card.span(0, after);
        match dir {
            "title" => {
                self.title_override = Some(card.text[after..].trim().to_string());
                Ok(None)
            }
            "param" => parse_params(cx, after).map(|p| Some(Item::Param(p))),
            "func" => parse_func(cx, after).map(|f| Some(Item::Func(f))),
            "model" => parse_model(cx, after).map(|m| Some(Item::Model(m))),
            "ic" => parse_ic(cx, after).map(|v| Some(Item::Ic(v))),
            "op" => {
                let toks = lex::tokens(&card.text, after).map_err(|e| cx.lex_err(e))?;
                if let Some(t) = toks.first() {
                    return Err(Diagnostic::error(codes::EXTRA_TOKENS, "`.op` takes no arguments")
                        .at(cx.tspan(t))
                        .help("remove what follows .op"));
                }
                Ok(Some(Item::Op(dspan)))
            }
            "dc" => {
                let toks = lex::tokens(&card.text, after).map_err(|e| cx.lex_err(e))?;
                if toks.len() < 4 {
                    return Err(Diagnostic::error(codes::MISSING_FIELD, "`.dc` needs a source name, start, stop and step")
                        .at(card.full_span())
                        .help("write .dc V1 0 5 0.1"));
                }
                if toks.len() > 4 {
                    self.error(
                        Diagnostic::warning(codes::IGNORED, "only the first sweep of `.dc` is used; the nested sweep is ignored")
                            .at(cx.span(toks[4].lo, toks.last().unwrap().hi)),
                    );
                }
                let source = cx.name(&toks[0]).ok_or_else(|| {
                    Diagnostic::error(codes::BAD_VALUE, "expected the name of a V or I source to sweep")
                        .at(cx.tspan(&toks[0]))
                })?;
                Ok(Some(Item::Dc(DcDef {
                    source,
                    start: cx.value(&toks[1], "the sweep start")?,
                    stop: cx.value(&toks[2], "the sweep stop")?,
                    step: cx.value(&toks[3], "the sweep step")?,
                    span: card.full_span(),
                })))
            }
            "tran" => {
                let toks = lex::tokens(&card.text, after).map_err(|e| cx.lex_err(e))?;
                let mut vals = Vec::new();
                let mut uic = false;
                for t in &toks {
                    if t.word().is_some_and(|w| w.eq_ignore_ascii_case("uic")) {
                        uic = true;
                        continue;
                    }
                    if vals.len() == 4 {
                        return Err(Diagnostic::error(codes::EXTRA_TOKENS, "too many values for `.tran`")
                            .at(cx.tspan(t))
                            .help("write .tran tstep tstop [tstart [tmax]] [uic]"));
                    }
                    vals.push(cx.value(t, "a time")?);
                }
                if vals.len() < 2 {
                    return Err(Diagnostic::error(codes::MISSING_FIELD, "`.tran` needs at least tstep and tstop")
                        .at(card.full_span())
                        .help("write .tran 0.01 10"));
                }
                let mut it = vals.into_iter();
                Ok(Some(Item::Tran(TranDef {
                    tstep: it.next().unwrap(),
                    tstop: it.next().unwrap(),
                    tstart: it.next(),
                    tmax: it.next(),
                    uic,
                    span: card.full_span(),
                })))
            }
            "options" | "option" | "opt" | "opts" => {
                let toks = lex::tokens(&card.text, after).map_err(|e| cx.lex_err(e))?;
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
                    if toks.get(i + 1).map(|t| &t.kind) == Some(&TokKind::Eq) {
                        let Some(v) = toks.get(i + 2) else {
                            return Err(Diagnostic::error(codes::BAD_PARAM, format!("option `{}` has no value", name.text))
                                .at(name.span));
                        };
                        // Word values (`method=gear`) are ngspice settings
                        // sncircuit does not use: kept as flags (warned about).
                        let value = match &v.kind {
                            TokKind::Word(w) if lex::spice_number(w).is_none() => None,
                            _ => Some(cx.value(v, "an option value")?),
                        };
                        out.push(OptionDef { name, value });
                        i += 3;
                    } else {
                        out.push(OptionDef { name, value: None });
                        i += 1;
                    }
                }
                Ok(Some(Item::Options(out)))
            }
            "save" | "print" | "probe" => self.save(cx, dir, after),
            "meas" | "measure" => self.meas(cx, after),
            "plot" | "temp" | "width" | "four" | "global"
            | "csparam" | "nodeset" => {
                self.error(
                    Diagnostic::warning(codes::IGNORED, format!("`.{dir}` is ignored by sncircuit"))
                        .at(dspan)
                        .note(if matches!(dir, "save" | "print" | "plot" | "probe" | "meas" | "measure" | "four") {
                            "sncircuit writes every node to its CSV output; use --nodes to choose"
                        } else {
                            "it has no effect on sncircuit's analyses"
                        }),
                );
                Ok(None)
            }
            "endc" => Err(Diagnostic::error(codes::UNKNOWN_DIRECTIVE, "`.endc` without `.control`")
                .at(dspan)
                .help("remove it")),
            "subckt" => {
                let def = parse_subckt(cx, after)?;
                self.open.push(def);
                Ok(None)
            }
            "ends" => {
                let toks = lex::tokens(&card.text, after).map_err(|e| cx.lex_err(e))?;
                let Some(mut def) = self.open.pop() else {
                    return Err(Diagnostic::error(codes::SUBCKT, "`.ends` without `.subckt`")
                        .at(dspan)
                        .help("remove it, or open the definition with .subckt NAME nodes…"));
                };
                def.body = def.body.to(card.full_span());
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
                Ok(None)
            }
            "if" | "else" | "elseif" | "endif" | "connect" => {
                Err(Diagnostic::error(codes::UNSUPPORTED_DIRECTIVE, format!("`.{dir}` is not supported by sncircuit"))
                    .at(dspan)
                    .label("not supported")
                    .help("flatten the deck: sncircuit netlists are flat lists of edges, capacitors and sources"))
            }
            "ac" | "noise" | "tf" | "sens" | "pz" | "disto" | "pss" | "sp" => {
                Err(Diagnostic::error(codes::UNSUPPORTED_DIRECTIVE, format!("analysis `.{dir}` is outside sncircuit's networks: it runs .op, .dc and .tran of resistive edges with node capacitors"))
                    .at(dspan)
                    .label("not supported")
                    .help("sncircuit runs .op, .dc and .tran"))
            }
            _ => Err(Diagnostic::error(codes::UNKNOWN_DIRECTIVE, format!("unknown directive `.{dir}`"))
                .at(dspan)
                .label("unknown")
                .help(suggest(dir, DIRECTIVES).map_or_else(
                    || "known directives: .title .param .func .include .model .ic .op .dc .tran .options .end".to_string(),
                    |s| format!("did you mean `.{s}`?"),
                ))),
        }
    }

    /// The value part of a V or I card: `[DC] v` or `DC=v`, at most one
    /// waveform `PULSE(…)`, `SIN(…)`, `EXP(…)`, `PWL(…) [r=…] [td=…]`
    /// (parentheses optional, commas optional), and an `AC mag [phase]`
    /// part that is ignored with a warning. Any order, as ngspice.
    fn source_spec(
        &mut self,
        cx: &CardCtx,
        el: &mut Element,
        rest: &[Tok],
        letter: &str,
    ) -> Result<(), Diagnostic> {
        let card = cx.card;
        let name = el.name.text.clone();
        let kw = |t: &Tok| t.word().map(str::to_ascii_lowercase);
        let is_val = |t: &Tok| match &t.kind {
            TokKind::Word(w) => lex::number_prefix(w).is_some(),
            TokKind::Expr { .. } => true,
            _ => false,
        };
        let mut i = 0;
        while i < rest.len() {
            let t = &rest[i];
            let k = kw(t);
            match k.as_deref() {
                Some("dc") => {
                    let mut j = i + 1;
                    if rest.get(j).map(|t| &t.kind) == Some(&TokKind::Eq) {
                        j += 1;
                    }
                    let Some(v) = rest.get(j) else {
                        return Err(Diagnostic::error(
                            codes::MISSING_FIELD,
                            format!("`DC` on {letter} `{name}` has no value"),
                        )
                        .at(cx.tspan(t))
                        .help("write V1 a 0 DC 5"));
                    };
                    if el.value.is_some() {
                        return Err(Diagnostic::error(
                            codes::EXTRA_TOKENS,
                            format!("{letter} `{name}` has two DC values"),
                        )
                        .at(cx.span(t.lo, v.hi))
                        .label("second DC value")
                        .help("give the DC value once: V1 a 0 DC 5"));
                    }
                    el.value = Some(cx.value(v, "a source value")?);
                    i = j + 1;
                }
                Some("ac") => {
                    let mut j = i + 1;
                    if rest.get(j).map(|t| &t.kind) == Some(&TokKind::Eq) {
                        j += 1;
                    }
                    let mut n = 0;
                    while n < 2 {
                        match rest.get(j) {
                            Some(t) if t.kind == TokKind::Comma => j += 1,
                            Some(t) if is_val(t) => {
                                j += 1;
                                n += 1;
                            }
                            _ => break,
                        }
                    }
                    self.error(
                        Diagnostic::warning(
                            codes::IGNORED,
                            format!("the AC part of `{name}` is ignored"),
                        )
                        .at(cx.span(t.lo, rest[j.max(i + 1) - 1].hi))
                        .note("sncircuit runs .op, .dc and .tran; AC analyses are outside its networks"),
                    );
                    i = j;
                }
                Some(w @ ("pulse" | "sin" | "exp" | "pwl")) => {
                    let kind = match w {
                        "pulse" => WaveKind::Pulse,
                        "sin" => WaveKind::Sin,
                        "exp" => WaveKind::Exp,
                        _ => WaveKind::Pwl,
                    };
                    if let Some(prev) = &el.wave {
                        return Err(Diagnostic::error(
                            codes::EXTRA_TOKENS,
                            format!("{letter} `{name}` has two waveforms"),
                        )
                        .at(cx.tspan(t))
                        .label(format!(
                            "already has {}",
                            prev.kind.keyword().to_ascii_uppercase()
                        ))
                        .help("a source has one transient waveform"));
                    }
                    let (spec, next) = self.wave(cx, kind, rest, i)?;
                    el.wave = Some(spec);
                    i = next;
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
                _ if is_val(t) && el.value.is_none() && el.wave.is_none() => {
                    el.value = Some(cx.value(t, "a source value")?);
                    i += 1;
                }
                _ => {
                    return Err(Diagnostic::error(
                        codes::EXTRA_TOKENS,
                        format!(
                            "unexpected `{}` in {letter} `{name}`",
                            &card.text[t.lo..t.hi]
                        ),
                    )
                    .at(cx.span(t.lo, rest.last().unwrap().hi))
                    .help(
                        "a source is written V1 n+ n- [DC] value [PULSE(…)|SIN(…)|EXP(…)|PWL(…)]",
                    ));
                }
            }
        }
        if el.value.is_none() && el.wave.is_none() {
            return Err(Diagnostic::error(
                codes::MISSING_FIELD,
                format!("{letter} `{name}` has no value"),
            )
            .at(card.full_span())
            .help("write V1 a 0 DC 5 or V1 a 0 PULSE(0 5 1m 1u 1u 1m 2m)"));
        }
        Ok(())
    }

    /// A waveform starting at `rest[i]` (its keyword); returns it and the
    /// index after it.
    fn wave(
        &mut self,
        cx: &CardCtx,
        kind: WaveKind,
        rest: &[Tok],
        i: usize,
    ) -> Result<(WaveSpec, usize), Diagnostic> {
        let kw_tok = &rest[i];
        let upper = kind.keyword().to_ascii_uppercase();
        let mut j = i + 1;
        let paren = rest.get(j).map(|t| &t.kind) == Some(&TokKind::LParen);
        if paren {
            j += 1;
        }
        let mut args = Vec::new();
        let mut params = Vec::new();
        let mut last_hi = rest[j - 1].hi;
        loop {
            let Some(t) = rest.get(j) else {
                if paren {
                    return Err(
                        Diagnostic::error(codes::LEX, format!("unclosed `(` in {upper}"))
                            .at(cx.span(kw_tok.lo, last_hi))
                            .help(format!("close the argument list: {upper}(…)")),
                    );
                }
                break;
            };
            match &t.kind {
                TokKind::Comma => {
                    j += 1;
                    continue;
                }
                TokKind::RParen if paren => {
                    last_hi = t.hi;
                    j += 1;
                    break;
                }
                _ => {}
            }
            // r= and td= (PWL), inside or after the parentheses.
            if let (Some(w), Some(TokKind::Eq)) = (t.word(), rest.get(j + 1).map(|t| &t.kind)) {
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
                    params.push(Param {
                        name: cx.name(t).unwrap(),
                        value: self.wave_value(cx, v)?,
                    });
                    last_hi = v.hi;
                    j += 3;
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
                break; // the next keyword of the card (dc=, ac=)
            }
            if !paren {
                // Without parentheses the arguments run to the next keyword.
                let is_value = match &t.kind {
                    TokKind::Word(w) => lex::number_prefix(w).is_some() || !is_source_keyword(w),
                    TokKind::Expr { .. } => true,
                    _ => false,
                };
                if !is_value {
                    break;
                }
            }
            args.push(self.wave_value(cx, t)?);
            last_hi = t.hi;
            j += 1;
        }
        // PWL: r= / td= may follow the parentheses.
        while kind == WaveKind::Pwl && j < rest.len() {
            let (Some(t), Some(eq), Some(v)) = (rest.get(j), rest.get(j + 1), rest.get(j + 2))
            else {
                break;
            };
            let lw = t.word().map(str::to_ascii_lowercase);
            if eq.kind != TokKind::Eq || !matches!(lw.as_deref(), Some("r" | "td")) {
                break;
            }
            params.push(Param {
                name: cx.name(t).unwrap(),
                value: self.wave_value(cx, v)?,
            });
            last_hi = v.hi;
            j += 3;
        }
        let span = cx.span(kw_tok.lo, last_hi);
        let (min, max) = match kind {
            WaveKind::Pulse => (2, 8),
            WaveKind::Sin => (2, 6),
            WaveKind::Exp => (2, 6),
            WaveKind::Pwl => (2, usize::MAX),
        };
        let usage = match kind {
            WaveKind::Pulse => "PULSE(v1 v2 [td [tr [tf [pw [per [np]]]]]])",
            WaveKind::Sin => "SIN(vo va [freq [td [theta [phase]]]])",
            WaveKind::Exp => "EXP(v1 v2 [td1 [tau1 [td2 [tau2]]]])",
            WaveKind::Pwl => "PWL(t1 v1 t2 v2 …) [r=time] [td=delay]",
        };
        if args.len() < min || args.len() > max || (kind == WaveKind::Pwl && args.len() % 2 == 1) {
            let what = if kind == WaveKind::Pwl && args.len() >= 2 {
                format!("{upper} has an odd number of values ({})", args.len())
            } else {
                format!(
                    "{upper} takes {} arguments, found {}",
                    if max == usize::MAX {
                        format!("at least {min}")
                    } else {
                        format!("{min} to {max}")
                    },
                    args.len()
                )
            };
            return Err(Diagnostic::error(codes::BAD_VALUE, what)
                .at(span)
                .label("here")
                .help(format!("write {usage}")));
        }
        Ok((
            WaveSpec {
                kind,
                args,
                params,
                span,
            },
            j,
        ))
    }

    /// A waveform argument: a number, `{expr}`, `'expr'` or a bare
    /// parameter name (ngspice accepts `PWL(0 0 t 1)`).
    fn wave_value(&self, cx: &CardCtx, t: &Tok) -> Result<SExpr, Diagnostic> {
        cx.value_or_name(t, "a waveform value")
    }

    fn element(&mut self, cx: &CardCtx) -> Result<Element, Diagnostic> {
        let card = cx.card;
        let first = card.text.chars().next().unwrap_or(' ');
        let kind = match first.to_ascii_lowercase() {
            'r' => ElementKind::R,
            'c' => ElementKind::C,
            'v' => ElementKind::V,
            'i' => ElementKind::I,
            'b' => ElementKind::B,
            c => {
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
                return Err(Diagnostic::error(codes::UNSUPPORTED_ELEMENT, msg)
                    .at(card.span(0, wl))
                    .label("unsupported element")
                    .help(help));
            }
        };
        let toks = lex::tokens(&card.text, 0).map_err(|e| cx.lex_err(e))?;
        let name = cx.name(&toks[0]).ok_or_else(|| {
            Diagnostic::error(codes::BAD_VALUE, "expected an element name").at(cx.tspan(&toks[0]))
        })?;
        let letter = match kind {
            ElementKind::R => "resistor",
            ElementKind::C => "capacitor",
            ElementKind::V => "voltage source",
            ElementKind::I => "current source",
            ElementKind::B => "behavioural source",
        };
        // Two nodes, as words.
        let mut nodes = Vec::new();
        for k in 1..=2 {
            match toks.get(k) {
                Some(t)
                    if t.word().is_some()
                        && toks.get(k + 1).map(|t| &t.kind) != Some(&TokKind::Eq) =>
                {
                    nodes.push(cx.name(t).unwrap())
                }
                other => {
                    let span = other.map(|t| cx.tspan(t)).unwrap_or_else(|| {
                        let end = card.text.len();
                        card.span(end, end)
                    });
                    return Err(Diagnostic::error(
                        codes::MISSING_FIELD,
                        format!("{letter} `{}` needs two nodes", name.text),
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
        let rest = &toks[3..];
        let mut el = Element {
            kind,
            name: name.clone(),
            nodes,
            value: None,
            model: None,
            params: Vec::new(),
            wave: None,
            span: card.full_span(),
        };
        match kind {
            ElementKind::B => {
                // B n+ n- I=expr: the expression is the rest of the card.
                let Some(t) = rest.first() else {
                    return Err(Diagnostic::error(
                        codes::MISSING_FIELD,
                        format!("behavioural source `{}` needs I=expression", name.text),
                    )
                    .at(card.full_span())
                    .help("write B1 a b I={3*pwr(V(a,b),0.4)}"));
                };
                let key = t.word().map(str::to_ascii_lowercase);
                if rest.get(1).map(|t| &t.kind) != Some(&TokKind::Eq)
                    || !matches!(key.as_deref(), Some("i") | Some("v"))
                {
                    return Err(Diagnostic::error(
                        codes::MISSING_FIELD,
                        format!("behavioural source `{}` needs I=expression", name.text),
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
                    .help(
                        "an edge is a voltage-controlled current: write I={expression of V(n+,n-)}",
                    ));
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
                    return Err(Diagnostic::error(
                        codes::MISSING_FIELD,
                        "empty expression after `I=`",
                    )
                    .at(cx.tspan(&rest[1]))
                    .help("write I={3*pwr(V(a,b),0.4)}"));
                }
                let e = expr::parse(body, base).map_err(|e| cx.expr_err(e))?;
                el.value = Some(cx.sexpr(&e));
            }
            ElementKind::V | ElementKind::I => self.source_spec(cx, &mut el, rest, letter)?,
            ElementKind::R | ElementKind::C => {
                let mut i = 0;
                if let Some(t) = rest.first() {
                    let is_param = rest.get(1).map(|t| &t.kind) == Some(&TokKind::Eq);
                    if !is_param {
                        match &t.kind {
                            // A word that starts like a number is a malformed value, not a model name.
                            TokKind::Word(w)
                                if lex::spice_number(w).is_none()
                                    && lex::number_prefix(w).is_none() =>
                            {
                                if kind == ElementKind::C {
                                    return Err(cx.value(t, "a capacitance").unwrap_err());
                                }
                                // A model name.
                                el.model = cx.name(t);
                            }
                            _ => {
                                el.value = Some(cx.value(
                                    t,
                                    if kind == ElementKind::R {
                                        "a resistance"
                                    } else {
                                        "a capacitance"
                                    },
                                )?)
                            }
                        }
                        i = 1;
                    }
                }
                // `R1 a b 1k RMOD`: a value, then a resistor model.
                if kind == ElementKind::R && el.value.is_some() {
                    if let Some(t) = rest.get(1) {
                        if t.word().is_some_and(|w| lex::number_prefix(w).is_none())
                            && rest.get(2).map(|t| &t.kind) != Some(&TokKind::Eq)
                        {
                            el.model = cx.name(t);
                            i = 2;
                        }
                    }
                }
                el.params = cx.params(&rest[i..], letter)?;
                if el.value.is_none() && el.model.is_none() {
                    // `r=` / `c=` forms.
                    let key = if kind == ElementKind::R {
                        ["r", "resistance"]
                    } else {
                        ["c", "capacitance"]
                    };
                    if let Some(pos) = el
                        .params
                        .iter()
                        .position(|p| key.contains(&p.name.text.as_str()))
                    {
                        el.value = Some(el.params.remove(pos).value);
                    } else {
                        return Err(Diagnostic::error(
                            codes::MISSING_FIELD,
                            format!("{letter} `{}` has no value", name.text),
                        )
                        .at(card.full_span())
                        .label("no value")
                        .help(if kind == ElementKind::R {
                            "write R1 a b 1k, R1 a b {expr}, or R1 a b MODEL with a .model card"
                        } else {
                            "write C1 a 0 1u"
                        }));
                    }
                }
            }
        }
        Ok(el)
    }
}

const DIRECTIVES: &[&str] = &[
    "title", "param", "func", "include", "model", "ic", "op", "dc", "tran", "options", "end",
    "subckt", "ends", "lib", "endl",
];

/// The cards of `.lib SECTION` … `.endl` in a library file (the range
/// between them).
fn lib_section(cards: &[Card], sec: &str) -> Option<std::ops::Range<usize>> {
    let head = |c: &Card| {
        let l = c.text.to_ascii_lowercase();
        let mut w = l.split_whitespace();
        (w.next() == Some(".lib")).then(|| (w.next().map(str::to_string), w.next().is_none()))
    };
    let start = cards
        .iter()
        .position(|c| head(c).is_some_and(|(n, one)| one && n.as_deref() == Some(sec)))?;
    let end = cards[start + 1..]
        .iter()
        .position(|c| c.text.to_ascii_lowercase().starts_with(".endl"))
        .map_or(cards.len(), |k| start + 1 + k);
    Some(start + 1..end)
}

/// Names of the `.lib SECTION` headers of a library file.
fn lib_sections(cards: &[Card]) -> Vec<String> {
    cards
        .iter()
        .filter_map(|c| {
            let l = c.text.to_ascii_lowercase();
            let w: Vec<&str> = l.split_whitespace().collect();
            (w.len() == 2 && w[0] == ".lib").then(|| w[1].to_string())
        })
        .collect()
}

/// `.subckt NAME port… [params:] [p=default …]`.
fn parse_subckt(cx: &CardCtx, after: usize) -> Result<SubcktDef, Diagnostic> {
    let toks = lex::tokens(&cx.card.text, after).map_err(|e| cx.lex_err(e))?;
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

/// Words up to `params:` or the first `name=value`, then the parameters.
fn nodes_then_params(
    cx: &CardCtx,
    toks: &[Tok],
    what: &str,
) -> Result<(Vec<Name>, Vec<Param>), Diagnostic> {
    let mut words = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if toks.get(i + 1).map(|t| &t.kind) == Some(&TokKind::Eq) {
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

/// `Xname node… SUBCKT [params:] [p=value …]`.
fn parse_instance(cx: &CardCtx) -> Result<Instance, Diagnostic> {
    let toks = lex::tokens(&cx.card.text, 0).map_err(|e| cx.lex_err(e))?;
    let name = cx.name(&toks[0]).ok_or_else(|| {
        Diagnostic::error(codes::BAD_VALUE, "expected an instance name").at(cx.tspan(&toks[0]))
    })?;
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

/// `V(a)` or `V(a,b)` at `toks[*i]`.
fn meas_probe(cx: &CardCtx, toks: &[Tok], i: &mut usize) -> Result<Probe, Diagnostic> {
    let bad = |t: Option<&Tok>| {
        Diagnostic::error(
            codes::BAD_VALUE,
            "expected a node voltage V(node) or V(node,node)",
        )
        .at(t
            .map(|t| cx.tspan(t))
            .unwrap_or_else(|| cx.card.full_span()))
        .help("`.meas` measures node voltages; branch currents i(…) are not supported")
    };
    let v = toks.get(*i);
    if !v
        .and_then(|t| t.word())
        .is_some_and(|w| w.eq_ignore_ascii_case("v"))
        || toks.get(*i + 1).map(|t| &t.kind) != Some(&TokKind::LParen)
    {
        return Err(bad(v));
    }
    let Some(pos) = toks.get(*i + 2).and_then(|t| cx.name(t)) else {
        return Err(bad(toks.get(*i + 2)));
    };
    let mut j = *i + 3;
    let mut neg = None;
    if toks.get(j).map(|t| &t.kind) == Some(&TokKind::Comma) {
        neg = toks.get(j + 1).and_then(|t| cx.name(t));
        if neg.is_none() {
            return Err(bad(toks.get(j + 1)));
        }
        j += 2;
    }
    if toks.get(j).map(|t| &t.kind) != Some(&TokKind::RParen) {
        return Err(bad(toks.get(j)));
    }
    *i = j + 1;
    Ok(Probe { pos, neg })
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
    if toks.get(*i).map(|t| &t.kind) == Some(&TokKind::Eq) {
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

/// Whether a title line reads like an element card (`R1 a b 1k`) or a
/// directive (`.tran 1m 10`): SPICE still takes it as the title.
fn looks_like_card(title: &str) -> bool {
    let w: Vec<&str> = title.split_whitespace().collect();
    let Some(first) = w.first() else { return false };
    let lower = first.to_ascii_lowercase();
    if let Some(d) = lower.strip_prefix('.') {
        return DIRECTIVES.contains(&d)
            || matches!(d, "ac" | "noise" | "tf" | "print" | "save" | "meas");
    }
    // An element name with a digit (`R1`, `Vin2`), two plain node words,
    // then a value: a title such as "RC filter test 1" is not a card.
    let word = |t: &str| t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    let element = lower.starts_with(|c: char| "rcvibxl".contains(c))
        && word(&lower)
        && lower.chars().any(|c| c.is_ascii_digit());
    element
        && w.len() >= 4
        && word(w[1])
        && word(w[2])
        && (lex::spice_number(w[3]).is_some()
            || w[3].starts_with('{')
            || matches!(
                w[3].to_ascii_lowercase().as_str(),
                "dc" | "pulse" | "sin" | "pwl" | "exp"
            )
            || w[3].contains('('))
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

/// The closest candidate within edit distance 2.
pub fn suggest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, _)| *d <= 2)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// `.param a=1 b={a*2} c = 3*a` (commas optional).
fn parse_params(cx: &CardCtx, after: usize) -> Result<Vec<Param>, Diagnostic> {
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
fn parse_func(cx: &CardCtx, after: usize) -> Result<FuncDef, Diagnostic> {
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
fn parse_model(cx: &CardCtx, after: usize) -> Result<ModelDef, Diagnostic> {
    let toks = lex::tokens(&cx.card.text, after).map_err(|e| cx.lex_err(e))?;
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
    if family.text == "pwl" {
        // file="..." or point pairs.
        if rest
            .iter()
            .any(|t| t.word().is_some_and(|w| w.eq_ignore_ascii_case("file")))
        {
            let params_toks: Vec<&Tok> = rest
                .iter()
                .filter(|t| !matches!(t.kind, TokKind::LParen | TokKind::RParen | TokKind::Comma))
                .collect();
            if let [k, eq, v] = params_toks.as_slice() {
                if k.word().is_some_and(|w| w.eq_ignore_ascii_case("file"))
                    && eq.kind == TokKind::Eq
                {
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
                    return Ok(ModelDef {
                        name,
                        family,
                        params: vec![],
                        table: ModelTable::File {
                            path,
                            span: cx.tspan(v),
                        },
                        span: cx.card.full_span(),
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
        let vals: Vec<&Tok> = rest
            .iter()
            .filter(|t| !matches!(t.kind, TokKind::LParen | TokKind::RParen | TokKind::Comma))
            .collect();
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
        return Ok(ModelDef {
            name,
            family,
            params: vec![],
            table: ModelTable::Points(pts),
            span: cx.card.full_span(),
        });
    }
    let params = cx.params(rest, "model")?;
    Ok(ModelDef {
        name,
        family,
        params,
        table: ModelTable::None,
        span: cx.card.full_span(),
    })
}

/// `.ic V(a)=1 V(b)={x}`.
fn parse_ic(cx: &CardCtx, after: usize) -> Result<Vec<IcDef>, Diagnostic> {
    let toks = lex::tokens(&cx.card.text, after).map_err(|e| cx.lex_err(e))?;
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
