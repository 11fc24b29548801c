//! Cards → [`Deck`]. Reads `.include`d files, checks each card's syntax and
//! reports every problem with its span. Names are resolved later (in the
//! model crate's elaboration).
//!
//! `Parser::run` (here) walks the cards and sends each one to its parser:
//! - `card`: what every card shares (spans, names, values, `k=v` lists,
//!   node lists);
//! - `element`: `R`, `C`, `B` and `X` cards, one function per kind, and
//!   the name and two nodes every element card starts with;
//! - `source`: the value part of `V` and `I` cards (DC, AC, waveforms);
//! - `directive`: the directives, dispatched by name;
//! - `definition`: `.param`, `.func`, `.model`, `.ic`;
//! - `meas`: `.save`/`.print` and `.meas`;
//! - `include`: `.include` and `.lib`.

mod card;
mod definition;
mod directive;
mod element;
mod include;
mod meas;
mod source;

use crate::ast::*;
use crate::diag::Diagnostic;
use crate::lex::{self, Card};
use crate::source::{SourceMap, Span};
use card::CardCtx;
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
    /// The deck; with errors, the cards that parsed.
    pub deck: Deck,
    /// The deck's file and every file it includes.
    pub sources: SourceMap,
    /// Errors and warnings, in card order.
    pub diagnostics: Vec<Diagnostic>,
}

impl Parsed {
    /// Whether any diagnostic is an error.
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
                    "include" | "inc" | "lib" => {
                        let read = if dir == "lib" {
                            self.lib(&cx, after, base, depth)
                        } else {
                            self.include(&cx, after, base, depth)
                        };
                        if let Err(d) = read {
                            self.error(d)
                        }
                    }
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
                match element::instance(&cx) {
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

    /// Adds an item to the innermost open `.subckt`, or to the deck.
    fn push_item(&mut self, item: Item) {
        match self.open.last_mut() {
            Some(def) => def.items.push(item),
            None => self.items.push(item),
        }
    }
}

/// The directives sncircuit reads (for suggestions and the title check).
const DIRECTIVES: &[&str] = &[
    "title", "param", "func", "include", "model", "ic", "op", "dc", "tran", "options", "end",
    "subckt", "ends", "lib", "endl",
];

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

/// The closest candidate within edit distance 2.
pub fn suggest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, _)| *d <= 2)
        // Ties go to the alphabetically first name, so that the hint does not
        // depend on the order of the candidates (often a HashMap's).
        .min_by_key(|&(d, c)| (d, c))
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
