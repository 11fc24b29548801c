//! Diagnostics: a located message with a label, notes and a help line,
//! rendered rustc-style (via `ariadne`) against the deck's [`SourceMap`].

use crate::source::{SourceMap, Span};
use std::fmt;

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
            message: message.into(),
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
        self.label = Some(label.into());
        self
    }

    pub fn note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    pub fn help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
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
        let name = file.name.clone();
        let mut range = span.range();
        range.start = range.start.min(file.text.len());
        range.end = range.end.clamp(range.start, file.text.len());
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
        let label =
            Label::new((name.clone(), range)).with_message(self.label.as_deref().unwrap_or("here"));
        b = b.with_label(label);
        for n in &self.notes {
            b = b.with_note(n);
        }
        if let Some(h) = &self.help {
            b = b.with_help(h);
        }
        let mut out = Vec::new();
        let mut srcs: Vec<(String, String)> = vec![(name, file.text.clone())];
        // ariadne needs every file it may reference; we only reference one.
        srcs.truncate(1);
        let head = format!(
            "{}: {}[{}]: {}\n",
            map.location(span),
            self.severity,
            self.code,
            self.message
        );
        if b.finish().write(ariadne::sources(srcs), &mut out).is_err() {
            return head;
        }
        let body = String::from_utf8_lossy(&out).into_owned();
        // ariadne repeats the message on its first line; keep our located head instead.
        let body = match body.split_once('\n') {
            Some((_, rest)) => rest.to_string(),
            None => body,
        };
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
