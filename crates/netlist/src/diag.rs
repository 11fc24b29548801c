//! Diagnostics: a located message with a label, notes and a help line,
//! rendered rustc-style (via `ariadne`) against the deck's [`SourceMap`].

use crate::source::{SourceFile, SourceMap, Span};
use std::fmt;

/// The most characters of a message, label, note or help kept (longer text,
/// such as a 100 MB token echoed in a message, is cut with a count).
pub const MAX_TEXT_CHARS: usize = 400;
/// The most characters of a source line shown under a diagnostic: a window
/// around the span, marked with `…` where cut.
pub const MAX_LINE_CHARS: usize = 160;
/// The most source lines a multi-line span shows.
pub const MAX_SPAN_LINES: usize = 6;

/// `s` cut to [`MAX_TEXT_CHARS`] characters, with how much was left out.
pub fn clip(s: String) -> String {
    match s.char_indices().nth(MAX_TEXT_CHARS) {
        None => s,
        Some((cut, _)) => {
            let rest = s[cut..].chars().count();
            format!("{}… ({rest} more characters)", &s[..cut])
        }
    }
}

/// The largest char boundary ≤ `i` (`i` clamped to the text).
fn floor_boundary(t: &str, i: usize) -> usize {
    let mut i = i.min(t.len());
    while !t.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// A small source for ariadne: the lines a span covers (at most
/// [`MAX_SPAN_LINES`]), each cut to a window of [`MAX_LINE_CHARS`]
/// characters around the span, and the span's range inside it. Rendering
/// costs O(window), not O(file): a deck with 30 000 diagnostics, or one
/// 100 MB line, renders in linear time and bounded output.
fn excerpt(
    file: &SourceFile,
    range: std::ops::Range<usize>,
) -> (String, usize, std::ops::Range<usize>) {
    let (l0, _) = file.line_col(range.start);
    let (l1, _) = file.line_col(range.end);
    let l1 = l1.min(l0 + MAX_SPAN_LINES - 1).min(file.line_count());
    let mut text = String::new();
    let (mut lo, mut hi) = (0usize, 0usize);
    for l in l0..=l1 {
        let lr = file.line_range(l);
        let line = &file.text[lr.clone()];
        // The part of this line the span covers, in line offsets.
        let a = range.start.clamp(lr.start, lr.end) - lr.start;
        let b = range.end.clamp(lr.start, lr.end) - lr.start;
        // A window of at most MAX_LINE_CHARS characters starting up to 40
        // bytes before the span.
        let (ws, we) = if line.len() <= MAX_LINE_CHARS {
            (0, line.len())
        } else {
            let ws = floor_boundary(line, a.saturating_sub(40));
            let mut we = ws;
            for (n, (i, c)) in line[ws..].char_indices().enumerate() {
                if n == MAX_LINE_CHARS {
                    break;
                }
                we = ws + i + c.len_utf8();
            }
            (ws, we)
        };
        let base = text.len();
        let lead = if ws > 0 { "…" } else { "" };
        text.push_str(lead);
        text.push_str(&line[ws..we]);
        if we < line.len() {
            text.push('…');
        }
        let into = |x: usize| base + lead.len() + x.clamp(ws, we) - ws;
        if l == l0 {
            lo = into(a);
        }
        hi = into(b);
        if l == l1 && range.end > lr.end && l1 > l0 {
            hi = text.len();
        }
        text.push('\n');
    }
    (text, l0 - 1, lo..hi.max(lo))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Warning,
    Error,
}

/// One message about the input.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Diagnostic {
    pub severity: Severity,
    /// A stable short code such as `E0103` (documented in `docs/netlist.md`).
    pub code: &'static str,
    pub message: String,
    #[serde(skip)]
    pub span: Option<Span>,
    /// Text placed under the caret.
    pub label: Option<String>,
    pub notes: Vec<String>,
    pub help: Option<String>,
    /// `file:line:col`, filled in when rendered against a source map (for JSON).
    pub location: Option<String>,
}

impl Diagnostic {
    pub fn error(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: clip(message.into()),
            span: None,
            label: None,
            notes: Vec::new(),
            help: None,
            location: None,
        }
    }

    pub fn warning(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }

    pub fn at(mut self, span: Span) -> Diagnostic {
        self.span = Some(span);
        self
    }

    pub fn label(mut self, label: impl Into<String>) -> Diagnostic {
        self.label = Some(clip(label.into()));
        self
    }

    pub fn note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(clip(note.into()));
        self
    }

    pub fn help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(clip(help.into()));
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// Fills `location` from the span.
    pub fn locate(&mut self, map: &SourceMap) {
        if let Some(s) = self.span {
            self.location = Some(map.location(s));
        }
    }

    /// Renders the diagnostic as text: a `file:line:col: severity[code]: message`
    /// head line followed by the source line with the span underlined, the
    /// label, notes and help.
    pub fn render(&self, map: &SourceMap, color: bool) -> String {
        use ariadne::{CharSet, Config, IndexType, Label, Report, ReportKind};
        let kind = match self.severity {
            Severity::Error => ReportKind::Error,
            Severity::Warning => ReportKind::Warning,
        };
        let Some(span) = self.span else {
            let mut s = format!("{}[{}]: {}\n", self.severity, self.code, self.message);
            for n in &self.notes {
                s.push_str(&format!("  = note: {n}\n"));
            }
            if let Some(h) = &self.help {
                s.push_str(&format!("  = help: {h}\n"));
            }
            return s;
        };
        let file = map.file(span.file);
        let name = clip(file.name.clone());
        let mut range = span.range();
        range.start = floor_boundary(&file.text, range.start);
        range.end = floor_boundary(&file.text, range.end.max(range.start));
        let (excerpt, line_offset, range) = excerpt(file, range);
        // ariadne 0.6 ignores `with_display_line_offset` in the margin, so
        // the excerpt is preceded by empty lines: O(lines before), not
        // O(bytes before), per diagnostic.
        let pad = "\n".repeat(line_offset);
        let snippet = pad + &excerpt;
        let range = range.start + line_offset..range.end + line_offset;
        let config = Config::default()
            .with_color(color)
            .with_char_set(CharSet::Unicode)
            .with_index_type(IndexType::Byte)
            .with_compact(false);
        let mut b = Report::build(kind, (name.clone(), range.clone()))
            .with_code(self.code)
            .with_message(&self.message)
            .with_config(config);
        // ariadne draws no underline for a label without a message (only
        // colour), so a plain-text rendering would show no caret at all.
        let label = Label::new((name.clone(), range.clone()))
            .with_message(self.label.as_deref().unwrap_or("here"));
        b = b.with_label(label);
        for n in &self.notes {
            b = b.with_note(n);
        }
        if let Some(h) = &self.help {
            b = b.with_help(h);
        }
        let mut out = Vec::new();
        let snippet_text = snippet.clone();
        let src = (name.clone(), ariadne::Source::from(snippet));
        let head = format!(
            "{}: {}[{}]: {}\n",
            map.location(span),
            self.severity,
            self.code,
            self.message
        );
        if b.finish().write(src, &mut out).is_err() {
            return head;
        }
        let body = String::from_utf8_lossy(&out).into_owned();
        // ariadne repeats the message on its first line; keep our located head instead.
        let mut body = match body.split_once('\n') {
            Some((_, rest)) => rest.to_string(),
            None => body,
        };
        // ariadne's `╭─[ file:line:col ]` counts the column in the excerpt;
        // where the line was cut in front, put the true location back.
        let first = &snippet_text[..range.start];
        let first = &first[first.rfind('\n').map_or(0, |i| i + 1)..];
        let shown = format!(
            "{}:{}:{}",
            name,
            snippet_text[..range.start].matches('\n').count() + 1,
            first.chars().count() + 1
        );
        let true_loc = map.location(span);
        if shown != true_loc {
            body = body.replacen(&shown, &true_loc, 1);
        }
        format!("{head}{body}")
    }
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Severity::Warning => write!(f, "warning"),
            Severity::Error => write!(f, "error"),
        }
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}[{}]: {}", self.severity, self.code, self.message)
    }
}

/// A list of diagnostics of which at least one is an error.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{} error(s) in the input", .0.iter().filter(|d| d.is_error()).count())]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    pub fn render(&self, map: &SourceMap, color: bool) -> String {
        self.0.iter().map(|d| d.render(map, color)).collect()
    }
}
