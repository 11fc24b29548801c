//! Robustness of `parse_str` + `elaborate` on hostile input.
//!
//! Properties checked for every input:
//! - neither parsing nor elaboration panics, and both finish quickly;
//! - every diagnostic with a span points inside an existing file, on
//!   character boundaries (`start <= end <= text.len()`), and renders;
//! - a circuit is returned exactly when there is no error, and its edge
//!   functions can be evaluated anywhere without panicking.
//!
//! Inputs: (a) random bytes, lossily converted to UTF-8; (a') random strings
//! over the characters that matter to the SPICE dialect; (b) valid decks
//! (the paper netlists and hand-written ones) mutated by deleting,
//! duplicating, swapping and replacing tokens and characters and by inserting
//! hostile snippets (10000 `(` or `-`, 1e400, 100000-character lines,
//! unicode, unbalanced braces and quotes, recursive definitions, includes).
//!
//! The default number of cases keeps the suite within a few seconds on two
//! cores; set `PROPTEST_CASES=20000` for a long campaign.

use proptest::prelude::*;
use sncircuit_model::elaborate;
use sncircuit_netlist::parse_str;
use std::path::Path;
use std::time::{Duration, Instant};

/// Wall-clock bound for one parse + elaborate. Inputs are at most a few
/// hundred kilobytes, which take milliseconds; the bound is generous so that
/// a loaded CI machine does not flake, yet catches anything super-linear.
const TIME_LIMIT: Duration = Duration::from_secs(5);

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn config(default: u32) -> ProptestConfig {
    ProptestConfig {
        cases: cases(default),
        // Shrinking 100 kB inputs is slow; a failure is reproducible from its seed.
        max_shrink_iters: 2000,
        ..ProptestConfig::default()
    }
}

/// Runs the whole front end on `text` and checks the properties above.
fn check(text: &str) -> Result<(), TestCaseError> {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let t0 = Instant::now();
    let parsed = parse_str("fuzz.cir", text, Some(&base));
    let el = elaborate(&parsed);
    let dt = t0.elapsed();
    prop_assert!(dt < TIME_LIMIT, "took {dt:?}");
    let nfiles = parsed.sources.files().count();
    for d in &el.diagnostics {
        if let Some(s) = d.span {
            prop_assert!((s.file.0 as usize) < nfiles, "{}: bad file id", d.code);
            let f = parsed.sources.file(s.file);
            prop_assert!(
                s.start <= s.end && s.end as usize <= f.text.len(),
                "{} `{}`: span {:?} outside `{}` ({} bytes)",
                d.code,
                d.message,
                s,
                f.name,
                f.text.len()
            );
            prop_assert!(
                f.text.is_char_boundary(s.start as usize)
                    && f.text.is_char_boundary(s.end as usize),
                "{} `{}`: span {:?} splits a character",
                d.code,
                d.message,
                s
            );
        }
        let r = d.render(&parsed.sources, false);
        prop_assert!(r.contains(d.code));
    }
    prop_assert_eq!(el.circuit.is_some(), !el.has_errors());
    if let Some(c) = &el.circuit {
        for e in &c.edges {
            for v in [
                0.0,
                1.0,
                -1.0,
                1e-300,
                -1e300,
                1e300,
                f64::NAN,
                f64::INFINITY,
            ] {
                let _ = e.func.eval(v);
                let _ = e.func.eval_slope(v);
            }
            let _ = e.func.cocontent(1.0);
            let _ = e.func.inverse(0.5);
            let _ = e.func.ngspice("V(a,b)");
            let _ = e.func.describe();
        }
        let _ = c.components();
    }
    Ok(())
}

/// Valid decks to mutate: the paper netlists and decks that use every card.
fn corpus() -> Vec<String> {
    let mut v: Vec<String> = [
        include_str!("../../../netlists/paper/cocontent.cir"),
        include_str!("../../../netlists/paper/example1.cir"),
        include_str!("../../../netlists/paper/example1-deadzone.cir"),
        include_str!("../../../netlists/paper/sec5.cir"),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push(
        "ngspice-style deck\n\
         * comment\n\
         .param w1=3 a1=0.4 rr={2*w1}\n\
         .func f(x, y) {x*pwr(y, a1)}\n\
         B1 v1 v2 I={w1*pwr(V(v1,v2),a1)} ; trailing comment\n\
         B2 v2 0 I={f(2, V(v2))} $ ngspice comment\n\
         B3 v3 0 I='tanh(V(v3)) + (V(v3) > 1 ? 1 : -1)*0'\n\
         B4 v3 v1 I={pwl(V(v3,v1), -1,-2, 0,0, 1,2)}\n\
         R1 v1 0 {rr*1k}\n\
         R2 v3 v2 4.7meg m=2\n\
         C1 v1 0 1u ic=2\n\
         C2 v2 0 10p\n\
         V1 v4 0 DC 5\n\
         I1 v4 v3 1m\n\
         R3 v4 0 1k\n\
         .ic V(v1)=1 V(v2)={w1}\n\
         + V(v3)=-1\n\
         .options reltol=1e-4 abstol=1e-12 gmin=1e-12\n\
         .op\n\
         .dc V1 0 5 0.5\n\
         .tran 1m 10m 0 1u uic\n\
         .end\n"
            .to_string(),
    );
    v.push(
        "models\n\
         .model fte power(w=1 alpha=0.5)\n\
         .model dz deadzone(w=1 d=1)\n\
         .model ch chua(ga=-1 gb=0.5 bp=1)\n\
         .model tn tunnel\n\
         .model jj josephson(ic=1 phi=1)\n\
         .model th tanh(is=1 vs=1)\n\
         .model fe pwl (-1,-2) (0,0) (1,3)\n\
         .model ln linear(w=2)\n\
         Re1 a b fte w=3 alpha=0.4\n\
         Re2 b c dz m=2\n\
         Re3 c d ch\n\
         Re4 d e tn\n\
         Re5 e f jj\n\
         Re6 f g th\n\
         Re7 g h fe\n\
         Re8 h 0 ln\n\
         .include \"fixtures/cycle_a.inc\"\n\
         .tran 0.01 1\n"
            .to_string(),
    );
    v
}

/// Hostile snippets to insert or to replace a token with.
fn snippets() -> Vec<String> {
    let mut v: Vec<String> = [
        "1e400",
        "-1e400",
        "1e-400",
        "{1e308*1e308}",
        "{0/0}",
        "{1/0}",
        "nan",
        "inf",
        "\n+",
        "\n+ ",
        "+",
        "\n",
        "\r\n",
        "\r",
        "\t",
        "\u{feff}",
        "é",
        "日本語",
        "\u{0}",
        "\u{10FFFF}",
        "🦀",
        "\u{301}",
        "{",
        "}",
        "{{",
        "}}",
        "'",
        "\"",
        "V(",
        "V(a,",
        "V()",
        "I(",
        "pwl(V(a),",
        ")",
        "(",
        ",",
        "=",
        "==",
        "**",
        "^",
        "?",
        ":",
        "$ ",
        ";",
        "*",
        "!",
        ".",
        ".end",
        ".control",
        ".endc",
        "\n.control\n",
        "\n.end\n",
        "\n.include \"fixtures/cycle_a.inc\"\n",
        "\n.include nonexistent.cir\n",
        "\n.include\n",
        "\n.param p={p}\n",
        "\n.param q={r} r={q}\n",
        "\n.func f(x) {f(x)}\n",
        "\n.func g() {1}\n",
        "\n.model m power(w=1 alpha=-1)\n",
        "\n.model p pwl file=\"nope.csv\"\n",
        "\n.model p pwl (1,1) (0,0)\n",
        "\nR9 a a 1\n",
        "\nC9 a b 1\n",
        "\nB9 a 0 I={V(zz)}\n",
        "\nB9 a 0 I={I(V1)}\n",
        "\nB9 0 0 I={1}\n",
        "\nV9 0 0 1\n",
        "pwr(",
        "1meg",
        "1.2.3",
        "0",
        "gnd",
        "R1",
        "V1",
        ".ic V(",
        "\n.dc V1 0 1e300 1e-300\n",
        "\n.tran 1e-300 1e300\n",
        "\n.options itl1=1e300 reltol\n",
        "m=0",
        "m=-1",
        "alpha=0",
        "w=1e308",
        "1e308",
        "-0",
        "\n.subckt x a b\n",
        "\nL1 a 0 1\n",
        "\nX1 a b sub\n",
        "PULSE(0 1)",
        "DC",
        "AC 1",
        "ic=",
        "file=",
        "uic",
        "\n.title\n",
        "\n.options\n",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push("(".repeat(10_000));
    v.push("-".repeat(10_000));
    v.push("!".repeat(10_000));
    v.push("+".repeat(10_000));
    v.push(format!("{{{}", "(".repeat(10_000)));
    v.push(format!("{{{}1{}}}", "(".repeat(10_000), ")".repeat(10_000)));
    v.push(format!("{{{}}}", "-".repeat(10_000)));
    v.push(format!("{{{}1}}", "2^".repeat(5_000)));
    v.push(format!("{{{}}}", "f(".repeat(3_000)));
    v.push(format!("{{{}1{}}}", "{".repeat(5_000), "}".repeat(5_000)));
    v.push("a".repeat(100_000));
    v.push("9".repeat(100_000));
    v.push(format!("\nR1 a 0 {{{}}}\n", "1+".repeat(20_000) + "1"));
    v.push(format!("\nB1 a 0 I={{{}V(a)}}\n", "V(a)*".repeat(5_000)));
    v.push("\n+ x".repeat(5_000));
    v.push(format!(
        "\n.param {}\n",
        (0..2_000)
            .map(|i| format!("p{i}={{p{}+1}}", i + 1))
            .collect::<Vec<_>>()
            .join(" ")
    ));
    v.push(format!(
        "\n.func f0(x) {{x}}\n{}",
        (1..300)
            .map(|i| format!(".func f{i}(x) {{f{}(x)+f{}(x)}}\n", i - 1, i - 1))
            .collect::<String>()
    ));
    v
}

/// Splits into tokens: runs of word characters, runs of blanks, single
/// punctuation characters. Concatenating the tokens gives the text back.
fn tokens(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut kind = 0u8;
    for (i, c) in s.char_indices() {
        let k = if c.is_alphanumeric() || c == '_' || c == '.' {
            1
        } else if c == ' ' || c == '\t' {
            2
        } else {
            3
        };
        if i > start && (k != kind || k == 3) {
            out.push(&s[start..i]);
            start = i;
        }
        kind = k;
    }
    if start < s.len() {
        out.push(&s[start..]);
    }
    out
}

#[derive(Debug, Clone)]
enum Mutation {
    DeleteToken(usize),
    DuplicateToken(usize),
    SwapTokens(usize, usize),
    ReplaceToken(usize, usize),
    DeleteChars(usize, usize),
    InsertChar(usize, char),
    Insert(usize, usize),
    DuplicateLine(usize),
    DeleteLine(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let p = any::<usize>();
    prop_oneof![
        p.prop_map(Mutation::DeleteToken),
        p.prop_map(Mutation::DuplicateToken),
        (p, p).prop_map(|(a, b)| Mutation::SwapTokens(a, b)),
        (p, p).prop_map(|(a, b)| Mutation::ReplaceToken(a, b)),
        (p, 1..40usize).prop_map(|(a, b)| Mutation::DeleteChars(a, b)),
        (p, any::<char>()).prop_map(|(a, c)| Mutation::InsertChar(a, c)),
        (p, p).prop_map(|(a, b)| Mutation::Insert(a, b)),
        (p, p).prop_map(|(a, b)| Mutation::Insert(a, b)),
        p.prop_map(Mutation::DuplicateLine),
        p.prop_map(Mutation::DeleteLine),
    ]
}

/// The byte offset of the `n`-th character boundary (modulo their count).
fn boundary(s: &str, n: usize) -> usize {
    let count = s.chars().count() + 1;
    let k = n % count;
    s.char_indices()
        .map(|(i, _)| i)
        .chain([s.len()])
        .nth(k)
        .unwrap()
}

fn apply(text: &str, m: &Mutation, snippets: &[String]) -> String {
    let toks = tokens(text);
    let nt = toks.len().max(1);
    let join = |t: &[&str]| t.concat();
    match *m {
        Mutation::DeleteToken(i) if !toks.is_empty() => {
            let mut t = toks.clone();
            t.remove(i % nt);
            join(&t)
        }
        Mutation::DuplicateToken(i) if !toks.is_empty() => {
            let mut t = toks.clone();
            let k = i % nt;
            t.insert(k, toks[k]);
            join(&t)
        }
        Mutation::SwapTokens(a, b) if !toks.is_empty() => {
            let mut t = toks.clone();
            t.swap(a % nt, b % nt);
            join(&t)
        }
        Mutation::ReplaceToken(i, s) if !toks.is_empty() => {
            let mut t = toks.clone();
            t[i % nt] = &snippets[s % snippets.len()];
            join(&t)
        }
        Mutation::DeleteChars(pos, len) => {
            let a = boundary(text, pos);
            let mut b = (a + len).min(text.len());
            while !text.is_char_boundary(b) {
                b += 1;
            }
            format!("{}{}", &text[..a], &text[b..])
        }
        Mutation::InsertChar(pos, c) => {
            let a = boundary(text, pos);
            format!("{}{c}{}", &text[..a], &text[a..])
        }
        Mutation::Insert(pos, s) => {
            let a = boundary(text, pos);
            format!(
                "{}{}{}",
                &text[..a],
                snippets[s % snippets.len()],
                &text[a..]
            )
        }
        Mutation::DuplicateLine(i) | Mutation::DeleteLine(i) => {
            let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
            if lines.is_empty() {
                return text.to_string();
            }
            let k = i % lines.len();
            if matches!(m, Mutation::DeleteLine(_)) {
                lines.remove(k);
            } else {
                lines.insert(k, lines[k]);
            }
            lines.concat()
        }
        _ => text.to_string(),
    }
}

/// Characters that mean something to the dialect, plus a few others.
const ALPHABET: &[char] = &[
    'R', 'C', 'V', 'I', 'B', 'L', 'r', 'v', 'a', 'b', 'e', 'k', 'm', 'u', 'p', 'w', 'x', 'f', '0',
    '1', '2', '9', '.', '+', '-', '*', '/', '^', '!', '<', '>', '=', '?', ':', '&', '|', ';', '$',
    '{', '}', '(', ')', ',', '\'', '"', ' ', ' ', '\t', '\n', '\n', '\r', 'é', '日', '\u{feff}',
];

#[test]
fn corpus_is_valid() {
    // The unmutated decks elaborate without errors, so mutations start from
    // meaningful input (the models deck includes an include cycle on purpose,
    // so only the others are required to be clean).
    for (i, d) in corpus().iter().enumerate() {
        check(d).unwrap();
        if i != 5 {
            let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
            let e = elaborate(&parse_str("c.cir", d, Some(&base)));
            assert!(!e.has_errors(), "corpus deck {i}: {:?}", e.diagnostics);
        }
    }
}

#[test]
fn every_snippet_alone_and_in_a_deck() {
    let corpus = corpus();
    for s in snippets() {
        check(&s).unwrap();
        check(&format!("t\n{s}\n")).unwrap();
        check(&format!("t\nR1 a 0 {s}\nB1 a 0 I={{{s}}}\n.param x={s}\n")).unwrap();
        for d in &corpus {
            let mid = boundary(d, d.chars().count() / 2);
            check(&format!("{}{s}{}", &d[..mid], &d[mid..])).unwrap();
        }
    }
}

fn codes(text: &str) -> Vec<&'static str> {
    check(text).unwrap();
    let e = elaborate(&parse_str("t.cir", text, None));
    e.diagnostics.iter().map(|d| d.code).collect()
}

fn chain(op: &str, leaf: &str, n: usize) -> String {
    vec![leaf; n].join(op)
}

/// Expressions at and beyond the depth and size limits: accepted up to the
/// limit, rejected with a located error beyond it, never a stack overflow
/// (test threads have 2 MiB of stack) or an exponential blow-up.
#[test]
fn depth_and_size_limits() {
    let k = sncircuit_netlist::expr::MAX_TREE_DEPTH;
    assert_eq!(
        codes(&format!("t\nR1 a 0 {{{}}}\n", chain("+", "1", k))),
        [""; 0]
    );
    assert_eq!(
        codes(&format!("t\nR1 a 0 {{{}}}\n", chain("+", "1", k + 2))),
        ["E0102"]
    );
    assert_eq!(
        codes(&format!(
            "t\nR1 a 0 1\nB1 a 0 I={{{}}}\n",
            chain("+", "V(a)", k)
        )),
        [""; 0]
    );
    assert_eq!(
        codes(&format!(
            "t\nR1 a 0 1\nB1 a 0 I={{{}}}\n",
            chain("^", "V(a)", k + 5)
        )),
        ["E0102"]
    );
    assert_eq!(
        codes(&format!(
            "t\nR1 a 0 1\nB1 a 0 I={{{}}}\n",
            chain("-", "V(a)", 100_000)
        )),
        ["E0102"]
    );
    let nested = format!(
        "{}{}{}",
        "-(".repeat(60),
        chain("*", "V(a)", k),
        ")".repeat(60)
    );
    assert_eq!(
        codes(&format!("t\nR1 a 0 1\nB1 a 0 I={{{nested}}}\n")),
        [""; 0]
    );
    // .func inlining: heights add up (three 250-deep bodies) ...
    let mut d = String::from("t\n");
    for f in ["f1", "f2", "f3"] {
        d.push_str(&format!(".func {f}(x) {{{}}}\n", chain("+", "x", 250)));
    }
    d.push_str("R1 a 0 1\nB1 a 0 I={f3(f2(f1(V(a))))}\n");
    assert_eq!(codes(&d), ["E0225"]);
    // ... and sizes multiply (2^60 copies of x).
    let mut d = String::from("t\n.func d0(x) {x+x}\n");
    for i in 1..60 {
        d.push_str(&format!(".func d{i}(x) {{d{}(x)+d{}(x)}}\n", i - 1, i - 1));
    }
    d.push_str("R1 a 0 1\nB1 a 0 I={d10(V(a))}\nB2 a 0 I={d59(V(a))}\n");
    assert_eq!(codes(&d), ["E0225"]);
    let inner = (0..60).fold(String::from("V(a)"), |acc, _| format!("dd({acc})"));
    assert_eq!(
        codes(&format!(
            "t\n.func dd(x) {{x+x}}\nR1 a 0 1\nB1 a 0 I={{{inner}}}\n"
        )),
        ["E0225"]
    );
    // 70 nested (not recursive) calls: E0211 says so.
    let mut d = String::from("t\n.func g0(x) {x}\n");
    for i in 1..70 {
        d.push_str(&format!(".func g{i}(x) {{g{}(x)}}\n", i - 1));
    }
    d.push_str("R1 a 0 1\nB1 a 0 I={g69(V(a))}\n");
    let e = elaborate(&parse_str("t.cir", &d, None));
    assert!(
        e.diagnostics
            .iter()
            .any(|d| d.code == "E0211" && d.message.contains("nested deeper")),
        "{:?}",
        e.diagnostics
    );
}

/// A B-source whose cocontent integrand overflows (ψ ≡ 1e308) or is noisy
/// must not make the adaptive quadrature subdivide 2^40 times.
#[test]
fn cocontent_of_hostile_expressions_terminates() {
    for body in [
        "1e308",
        "1e308*V(a)",
        "floor(1e9*V(a))*1e-9",
        "sin(1e12*V(a))",
        "V(a)*1e308*10",
    ] {
        let e = elaborate(&parse_str(
            "t.cir",
            &format!("t\nR1 a 0 1\nB1 a 0 I={{{body}}}\n"),
            None,
        ));
        let c = e
            .circuit
            .unwrap_or_else(|| panic!("{body}: {:?}", e.diagnostics));
        let t0 = Instant::now();
        for v in [1.0, -3.0, 1e3] {
            let _ = c.edges[1].func.cocontent(v);
        }
        assert!(t0.elapsed() < TIME_LIMIT, "{body}: {:?}", t0.elapsed());
    }
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..3000)) {
        check(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn random_dialect_strings(chars in proptest::collection::vec(proptest::sample::select(ALPHABET), 0..1500)) {
        let s: String = chars.into_iter().collect();
        check(&s)?;
        check(&format!("t\nB1 a 0 I={{{s}}}\n"))?;
    }

    #[test]
    fn mutated_decks(deck in 0usize..6, muts in proptest::collection::vec(mutation(), 1..10)) {
        let corpus = corpus();
        let snippets = snippets();
        let mut text = corpus[deck % corpus.len()].clone();
        for m in &muts {
            text = apply(&text, m, &snippets);
            // Keep inputs bounded: repeated 100 kB insertions add nothing.
            if text.len() > 400_000 {
                break;
            }
        }
        check(&text)?;
    }
}
