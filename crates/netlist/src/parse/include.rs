//! `.include FILE` and `.lib FILE SECTION`: reading another file's cards
//! in place, with the cycle, depth and size checks, and the sections of a
//! library file.

use super::card::CardCtx;
use super::{codes, suggest, Parser, MAX_INCLUDE_DEPTH};
use crate::diag::Diagnostic;
use crate::lex::{self, Card, Tok, TokKind};
use crate::source::{FileId, Span};
use std::path::{Path, PathBuf};

impl Parser {
    /// `.lib FILE SECTION` reads only that section of FILE; `.lib SECTION`
    /// (one word) opens a section inside a library file, whose cards are
    /// read when they are reached (a deck read from the top reads every
    /// section, as `.include` would); `.endl` closes it.
    pub(super) fn lib(
        &mut self,
        cx: &CardCtx,
        after: usize,
        base: Option<&Path>,
        depth: usize,
    ) -> Result<(), Diagnostic> {
        let toks = cx.tokens(after)?;
        match toks.as_slice() {
            [_] => Ok(()), // a section header met while reading a file whole
            [file, section] => {
                let Some(sec) = section.word() else {
                    return Err(Diagnostic::error(
                        codes::BAD_VALUE,
                        "expected a library section name",
                    )
                    .at(cx.tspan(section))
                    .help("write .lib \"models.lib\" tt"));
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
            _ => Err(
                Diagnostic::error(codes::MISSING_FIELD, "`.lib` needs a file and a section")
                    .at(cx.card.full_span())
                    .help("write .lib \"models.lib\" tt"),
            ),
        }
    }

    /// `.include FILE`: the file's cards in place of the card.
    pub(super) fn include(
        &mut self,
        cx: &CardCtx,
        after: usize,
        base: Option<&Path>,
        depth: usize,
    ) -> Result<(), Diagnostic> {
        let toks = cx.tokens(after)?;
        self.include_tokens(cx, &toks, base, depth, None)
    }

    /// Reads the file named by `toks` (the argument of `.include`, or the
    /// file of `.lib FILE SECTION`, then only that `section`) in place of
    /// the card; `base` is the directory of the including file.
    fn include_tokens(
        &mut self,
        cx: &CardCtx,
        toks: &[Tok],
        base: Option<&Path>,
        depth: usize,
        section: Option<(String, Span)>,
    ) -> Result<(), Diagnostic> {
        let (path_text, span) = include_path(cx, toks)?;
        if depth + 1 > MAX_INCLUDE_DEPTH {
            return Err(Diagnostic::error(
                codes::INCLUDE_DEPTH,
                format!("`.include` nested deeper than {MAX_INCLUDE_DEPTH} files"),
            )
            .at(span));
        }
        let rel = PathBuf::from(&path_text);
        let full = if rel.is_absolute() {
            rel
        } else {
            base.map(|b| b.join(&rel)).unwrap_or(rel)
        };
        let canon = std::fs::canonicalize(&full).map_err(|e| {
            Diagnostic::error(
                codes::INCLUDE_MISSING,
                format!("cannot open included file `{}`: {e}", full.display()),
            )
            .at(span)
            .label("included here")
            .help("include paths are relative to the file that includes them")
        })?;
        // A library section is its own unit: a section may read another
        // section of the same file (common in PDK libraries).
        let key = match &section {
            Some((sec, _)) => PathBuf::from(format!("{}#{sec}", canon.display())),
            None => canon.clone(),
        };
        self.check_cycle(&key, &full, span)?;
        let mut cards = self.read_included(&canon, &full, span)?;
        if let Some((sec, sec_span)) = section {
            cards = section_cards(cards, &sec, sec_span, &full)?;
        }
        self.stack.push(key);
        let inc_base = canon.parent().map(Path::to_path_buf);
        self.run(cards, inc_base.as_deref(), depth + 1);
        self.stack.pop();
        Ok(())
    }

    /// An include of `key` (a file, or a file's section) that is already
    /// being read closes a cycle: an error with the chain.
    fn check_cycle(&self, key: &PathBuf, full: &Path, span: Span) -> Result<(), Diagnostic> {
        let Some(pos) = self.stack.iter().position(|p| p == key) else {
            return Ok(());
        };
        let chain: Vec<String> = self.stack[pos..]
            .iter()
            .chain(std::iter::once(key))
            .map(|p| p.display().to_string())
            .collect();
        Err(Diagnostic::error(
            codes::INCLUDE_CYCLE,
            format!("`.include` cycle: `{}` includes itself", full.display()),
        )
        .at(span)
        .label("this include closes the cycle")
        .note(format!("chain: {}", chain.join(" -> ")))
        .help("remove one of the .include cards of the cycle"))
    }

    /// Reads the included file (within what is left of the size budget),
    /// adds it to the sources and splits it into cards.
    fn read_included(
        &mut self,
        canon: &Path,
        full: &Path,
        span: Span,
    ) -> Result<Vec<Card>, Diagnostic> {
        let budget = crate::source::MAX_SOURCE_BYTES.saturating_sub(self.sources.total_bytes());
        let text = crate::source::read_source(canon, budget).map_err(|e| {
            let d = Diagnostic::error(
                codes::INCLUDE_MISSING,
                format!("cannot read included file `{}`: {e}", full.display()),
            )
            .at(span);
            match e {
                crate::source::ReadError::Io(_) => d,
                _ => d.help(e.help()),
            }
        })?;
        let fid: FileId =
            self.sources
                .add(full.display().to_string(), Some(canon.to_path_buf()), text);
        let text = self.sources.file(fid).text.clone();
        Ok(lex::cards(fid, &text, false).1)
    }
}

/// The file name of an `.include` card: its one token.
fn include_path(cx: &CardCtx, toks: &[Tok]) -> Result<(String, Span), Diagnostic> {
    let missing = || {
        Diagnostic::error(codes::MISSING_FIELD, "`.include` needs a file name")
            .at(cx.card.full_span())
            .help("write .include \"file.cir\"")
    };
    match toks {
        [t] => match &t.kind {
            TokKind::Word(w) => Ok((w.clone(), cx.tspan(t))),
            TokKind::Str(s) => Ok((s.clone(), cx.tspan(t))),
            TokKind::Expr { text, .. } => Ok((text.clone(), cx.tspan(t))),
            _ => Err(missing()),
        },
        [] => Err(missing()),
        [_, extra, ..] => Err(Diagnostic::error(
            codes::EXTRA_TOKENS,
            "`.include` takes exactly one file name",
        )
        .at(cx.tspan(extra))
        .help("quote a path that contains blanks: .include \"my file.cir\"")),
    }
}

/// The cards of section `sec` of the library file `full`; a missing
/// section is an error that names the file's sections.
fn section_cards(
    mut cards: Vec<Card>,
    sec: &str,
    sec_span: Span,
    full: &Path,
) -> Result<Vec<Card>, Diagnostic> {
    if let Some(r) = lib_section(&cards, sec) {
        return Ok(cards.drain(r).collect());
    }
    let names = lib_sections(&cards);
    let known: Vec<&str> = names.iter().map(String::as_str).collect();
    let d = Diagnostic::error(
        codes::INCLUDE_MISSING,
        format!("library `{}` has no section `{sec}`", full.display()),
    )
    .at(sec_span)
    .label("no `.lib` section of this name");
    Err(match suggest(sec, &known) {
        Some(s) => d.help(format!("did you mean `{s}`?")),
        None if known.is_empty() => d.help("the file defines no `.lib NAME` … `.endl` section"),
        None => d.help(format!("its sections: {}", known.join(", "))),
    })
}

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
