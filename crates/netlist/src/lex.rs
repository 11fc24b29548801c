//! Line level: comments, continuation lines, cards, and tokens.
//!
//! A *card* is one logical line: a physical line plus its `+` continuation
//! lines, with comments removed. Its text keeps a map back to file offsets so
//! that every token and sub-expression gets an exact [`Span`].

use crate::source::{FileId, Span};

#[derive(Debug, Clone, Copy)]
struct Seg {
    /// Offset in the card text.
    log: usize,
    /// Offset in the file.
    file: usize,
    len: usize,
}

/// One logical line.
#[derive(Debug, Clone)]
pub struct Card {
    pub file: FileId,
    pub text: String,
    /// 1-based physical line the card starts on.
    pub line: usize,
    segs: Vec<Seg>,
}

impl Card {
    /// File span of card-text offsets `lo..hi`.
    pub fn span(&self, lo: usize, hi: usize) -> Span {
        // Widen to whole characters: callers often mark "one byte" at an
        // offset that may start a multi-byte character.
        let t = &self.text;
        let mut lo = lo.min(t.len());
        while !t.is_char_boundary(lo) {
            lo -= 1;
        }
        let mut hi = hi.max(lo).min(t.len());
        while !t.is_char_boundary(hi) {
            hi += 1;
        }
        Span::new(self.file, self.map(lo, false), self.map(hi, true))
    }

    /// Span of the whole card.
    pub fn full_span(&self) -> Span {
        self.span(0, self.text.len())
    }

    fn map(&self, off: usize, is_end: bool) -> usize {
        // Last segment starting at or before `off` (for an end offset, strictly before
        // when it sits exactly on a segment start, so a span never runs into the next line).
        // Segments are sorted by `log`: binary search keeps long cards linear.
        let k = self
            .segs
            .partition_point(|s| s.log < off || (!is_end && s.log == off));
        let best = self.segs[k.saturating_sub(1)];
        best.file + (off.saturating_sub(best.log)).min(best.len)
    }
}

/// Removes an end-of-line comment (`;` or `//` anywhere, `$` after a blank)
/// outside quotes and braces, as ngspice does. Returns the length of the code part.
fn code_len(line: &str) -> usize {
    let b = line.as_bytes();
    let mut depth = 0i32;
    let mut quote: Option<u8> = None;
    for i in 0..b.len() {
        let c = b[i];
        if let Some(q) = quote {
            if c == q {
                quote = None;
            }
            continue;
        }
        match c {
            b'"' | b'\'' => quote = Some(c),
            b'{' => depth += 1,
            b'}' => depth -= 1,
            b';' if depth <= 0 => return i,
            b'/' if depth <= 0 && b.get(i + 1) == Some(&b'/') => return i,
            // ngspice: `$` after a blank starts a comment (`2 $c` is 2).
            b'$' if depth <= 0 && (i == 0 || b[i - 1] == b' ' || b[i - 1] == b'\t') => {
                return i;
            }
            _ => {}
        }
    }
    b.len()
}

/// Splits a file into cards. When `has_title` the first physical line is the
/// deck title and is returned separately (text and span).
pub fn cards(file: FileId, text: &str, has_title: bool) -> (Option<(String, Span)>, Vec<Card>) {
    let mut out: Vec<Card> = Vec::new();
    let mut title = None;
    let mut offset = 0usize;
    for (idx, raw) in text.split_inclusive('\n').enumerate() {
        let line_no = idx + 1;
        let start = offset;
        offset += raw.len();
        let line = raw.trim_end_matches(['\n', '\r']);
        if idx == 0 && has_title {
            let t = line.trim_start_matches('\u{feff}');
            let lead = line.len() - t.len();
            title = Some((
                t.trim().to_string(),
                Span::new(file, start + lead, start + line.len()),
            ));
            continue;
        }
        let trimmed = line.trim_start();
        let lead = line.len() - trimmed.len();
        if trimmed.is_empty() || trimmed.starts_with('*') {
            continue;
        }
        let code = &line[..code_len(line)];
        if let Some(rest) = trimmed.strip_prefix('+') {
            let rest_start = start + lead + 1;
            let rest = &rest[..code.len().saturating_sub(lead + 1).min(rest.len())];
            if let Some(card) = out.last_mut() {
                if card.file == file {
                    let t0 = rest.trim_start();
                    let skip = rest.len() - t0.len();
                    let t = t0.trim_end();
                    if t.is_empty() {
                        continue;
                    }
                    card.text.push(' ');
                    card.segs.push(Seg {
                        log: card.text.len(),
                        file: rest_start + skip,
                        len: t.len(),
                    });
                    card.text.push_str(t);
                    continue;
                }
            }
            // A continuation with nothing to continue: keep it as its own card
            // so that the parser reports it.
            let t = rest.trim_end();
            out.push(Card {
                file,
                text: format!("+{t}"),
                line: line_no,
                segs: vec![Seg {
                    log: 0,
                    file: rest_start - 1,
                    len: t.len() + 1,
                }],
            });
            continue;
        }
        let t = code[lead..].trim_end();
        if t.is_empty() {
            continue;
        }
        out.push(Card {
            file,
            text: t.to_string(),
            line: line_no,
            segs: vec![Seg {
                log: 0,
                file: start + lead,
                len: t.len(),
            }],
        });
    }
    (title, out)
}

/// Token kinds of a card.
#[derive(Debug, Clone, PartialEq)]
pub enum TokKind {
    /// A bare word: name, number, keyword.
    Word(String),
    /// `{...}` or `'...'`: an expression; `inner` is its card-text offset.
    Expr {
        text: String,
        inner: usize,
    },
    /// `"..."`.
    Str(String),
    LParen,
    RParen,
    Comma,
    Eq,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Tok {
    pub kind: TokKind,
    pub lo: usize,
    pub hi: usize,
}

impl Tok {
    pub fn word(&self) -> Option<&str> {
        match &self.kind {
            TokKind::Word(w) => Some(w),
            _ => None,
        }
    }
}

/// A tokenisation problem: offset range in card text and message.
#[derive(Debug, Clone)]
pub struct LexError {
    pub lo: usize,
    pub hi: usize,
    pub msg: String,
    pub help: Option<String>,
}

/// Tokenises card text starting at `from`.
pub fn tokens(text: &str, from: usize) -> Result<Vec<Tok>, LexError> {
    let b = text.as_bytes();
    let mut i = from;
    let mut out = Vec::new();
    while i < b.len() {
        let c = b[i];
        match c {
            b' ' | b'\t' | b'\r' | b'\n' => i += 1,
            b'(' => {
                out.push(Tok {
                    kind: TokKind::LParen,
                    lo: i,
                    hi: i + 1,
                });
                i += 1
            }
            b')' => {
                out.push(Tok {
                    kind: TokKind::RParen,
                    lo: i,
                    hi: i + 1,
                });
                i += 1
            }
            b',' => {
                out.push(Tok {
                    kind: TokKind::Comma,
                    lo: i,
                    hi: i + 1,
                });
                i += 1
            }
            b'=' => {
                out.push(Tok {
                    kind: TokKind::Eq,
                    lo: i,
                    hi: i + 1,
                });
                i += 1
            }
            b'{' => {
                let mut depth = 0usize;
                let mut j = i;
                while j < b.len() {
                    match b[j] {
                        b'{' => depth += 1,
                        b'}' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        _ => {}
                    }
                    j += 1;
                }
                if j >= b.len() {
                    return Err(LexError {
                        lo: i,
                        hi: b.len(),
                        msg: "unclosed `{`".into(),
                        help: Some("close the expression with `}` on the same card".into()),
                    });
                }
                out.push(Tok {
                    kind: TokKind::Expr {
                        text: text[i + 1..j].to_string(),
                        inner: i + 1,
                    },
                    lo: i,
                    hi: j + 1,
                });
                i = j + 1;
            }
            b'}' => {
                return Err(LexError {
                    lo: i,
                    hi: i + 1,
                    msg: "unmatched `}`".into(),
                    help: Some("remove it, or open the expression with `{`".into()),
                })
            }
            b'\'' | b'"' => {
                let q = c;
                let Some(rel) = text[i + 1..].find(q as char) else {
                    return Err(LexError {
                        lo: i,
                        hi: b.len(),
                        msg: format!("unclosed quote `{}`", q as char),
                        help: Some("close the quoted text on the same card".into()),
                    });
                };
                let j = i + 1 + rel;
                let inner = text[i + 1..j].to_string();
                let kind = if q == b'"' {
                    TokKind::Str(inner)
                } else {
                    TokKind::Expr {
                        text: inner,
                        inner: i + 1,
                    }
                };
                out.push(Tok {
                    kind,
                    lo: i,
                    hi: j + 1,
                });
                i = j + 1;
            }
            _ => {
                let mut j = i;
                while j < b.len()
                    && !matches!(
                        b[j],
                        b' ' | b'\t' | b'(' | b')' | b',' | b'=' | b'{' | b'}' | b'\'' | b'"'
                    )
                {
                    j += 1;
                }
                out.push(Tok {
                    kind: TokKind::Word(text[i..j].to_string()),
                    lo: i,
                    hi: j,
                });
                i = j;
            }
        }
    }
    Ok(out)
}

/// Parses a SPICE number with engineering suffix (`1k`, `2.2u`, `1meg`,
/// `3mil`, `1e-3`, `10kOhm`). Trailing letters after the scale factor are
/// units and ignored, as in SPICE. Returns `None` if the word does not start
/// like a number.
pub fn spice_number(word: &str) -> Option<f64> {
    let (v, rest) = number_prefix(word)?;
    // Anything left must be letters (units).
    if rest.chars().all(|c| c.is_ascii_alphabetic()) {
        Some(v)
    } else {
        None
    }
}

/// Parses the longest numeric prefix with its scale suffix and unit letters;
/// returns the value and the unparsed rest (which starts with a non-letter).
pub fn number_prefix(s: &str) -> Option<(f64, &str)> {
    let b = s.as_bytes();
    let mut i = 0;
    if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
        i += 1;
    }
    let int_start = i;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
    }
    let mut digits = i - int_start;
    if i < b.len() && b[i] == b'.' {
        i += 1;
        let f = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        digits += i - f;
    }
    if digits == 0 {
        return None;
    }
    // Exponent only if followed by digits.
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        let d = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j > d {
            i = j;
        }
    }
    let mantissa: f64 = s[..i].parse().ok()?;
    let rest = &s[i..];
    // Only the first three bytes decide the suffix (lower-casing the whole
    // rest of the card made a `.param` card with 10⁵ continuations
    // quadratic).
    let lower: Vec<u8> = rest
        .bytes()
        .take(3)
        .map(|c| c.to_ascii_lowercase())
        .collect();
    let (scale, used) = if lower.starts_with(b"meg") {
        (1e6, 3)
    } else if lower.starts_with(b"mil") {
        (25.4e-6, 3)
    } else {
        match lower.first() {
            Some(b't') => (1e12, 1),
            Some(b'g') => (1e9, 1),
            Some(b'k') => (1e3, 1),
            Some(b'm') => (1e-3, 1),
            Some(b'u') => (1e-6, 1),
            Some(b'n') => (1e-9, 1),
            Some(b'p') => (1e-12, 1),
            Some(b'f') => (1e-15, 1),
            // No atto: ngspice 39 reads `1a` (and `1A`, amperes) as 1.
            _ => (1.0, 0),
        }
    };
    let mut k = used;
    let rb = rest.as_bytes();
    while k < rb.len() && rb[k].is_ascii_alphabetic() {
        k += 1;
    }
    Some((mantissa * scale, &rest[k..]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers() {
        let cases = [
            ("1k", 1e3),
            ("2.2u", 2.2e-6),
            ("1meg", 1e6),
            ("1MEG", 1e6),
            ("1M", 1e-3),
            ("3mil", 3.0 * 25.4e-6),
            ("1e-3", 1e-3),
            ("10kOhm", 1e4),
            ("1F", 1e-15),
            ("5V", 5.0),
            ("-4", -4.0),
            (".5", 0.5),
            ("1.5e3k", 1.5e6),
            ("2t", 2e12),
            ("7g", 7e9),
            ("3n", 3e-9),
            ("4p", 4e-12),
        ];
        for (s, v) in cases {
            let got = spice_number(s).unwrap();
            assert!((got - v).abs() <= 1e-12 * v.abs(), "{s}: {got} vs {v}");
        }
        assert_eq!(spice_number("abc"), None);
        assert_eq!(spice_number("1.2.3"), None);
        assert_eq!(spice_number("-"), None);
    }

    #[test]
    fn continuation_and_comments() {
        let text = "title\nR1 a b 1k ; comment\n* full comment\n+ tc1=0 $ more\nV1 a 0 5\n";
        let (t, c) = cards(FileId(0), text, true);
        assert_eq!(t.unwrap().0, "title");
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].text, "R1 a b 1k tc1=0");
        let s = c[0].span(10, 13);
        assert_eq!(&text[s.range()], "tc1");
        assert_eq!(c[1].line, 5);
    }
}
