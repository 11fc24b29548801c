//! Snapshot tests of rendered diagnostics, one per error kind.
//!
//! Every case parses and elaborates a small deck, checks that a diagnostic
//! with the expected code is reported with a span inside its file, and
//! snapshots the plain-text rendering of *all* diagnostics (head line
//! `file:line:col: error[CODE]: message`, the ariadne snippet with the caret
//! and label, notes and help). The snapshots are reviewed by hand: each one
//! must point at the offending text and say how to fix it.
//!
//! Regenerate with `INSTA_UPDATE=always cargo test -p sncircuit-model --test diagnostics`
//! and read the diff before committing.

use sncircuit_model::elaborate;
use sncircuit_netlist::{parse_str, Diagnostic};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// Parses and elaborates `text` as file `deck.cir` (includes resolved in
/// `tests/fixtures`), checks that some diagnostic has `code` and that every
/// span is inside its file, and returns the rendered diagnostics with the
/// fixture path replaced by `<fixtures>` so that snapshots do not depend on
/// where the repository lives.
fn render(code: &str, text: &str) -> String {
    let dir = fixtures();
    let parsed = parse_str("deck.cir", text, Some(&dir));
    let el = elaborate(&parsed);
    for d in &el.diagnostics {
        if let Some(s) = d.span {
            let f = parsed.sources.file(s.file);
            assert!(
                s.start <= s.end && s.end as usize <= f.text.len(),
                "{}: span {s:?} outside `{}` ({} bytes)",
                d.code,
                f.name,
                f.text.len()
            );
        }
    }
    assert!(
        el.diagnostics.iter().any(|d: &Diagnostic| d.code == code),
        "expected a diagnostic {code}, got {:?}",
        el.diagnostics
            .iter()
            .map(|d| format!("{}: {}", d.code, d.message))
            .collect::<Vec<_>>()
    );
    if el.diagnostics.iter().any(|d| d.is_error()) {
        assert!(el.circuit.is_none(), "a circuit despite errors");
    }
    let mut out = String::new();
    for d in &el.diagnostics {
        out.push_str(&d.render(&parsed.sources, false));
    }
    let mut prefixes = vec![dir.display().to_string()];
    if let Ok(c) = std::fs::canonicalize(&dir) {
        prefixes.push(c.display().to_string());
    }
    // Longest first so that one prefix of another is not replaced half-way.
    prefixes.sort_by_key(|p| std::cmp::Reverse(p.len()));
    for p in prefixes {
        out = out.replace(&p, "<fixtures>");
    }
    out
}

macro_rules! case {
    ($name:ident, $code:expr, $deck:expr) => {
        #[test]
        fn $name() {
            let deck: &str = $deck;
            let out = render($code, deck);
            insta::with_settings!({ description => deck, omit_expression => true }, {
                insta::assert_snapshot!(stringify!($name), out);
            });
        }
    };
}

// ---------------------------------------------------------------- parse errors

case!(unclosed_brace, "E0101", "t\nR1 a 0 {1+2\nR2 a 0 1k\n");
case!(unclosed_quote, "E0101", "t\nB1 a 0 I='V(a)*2\nR2 a 0 1k\n");
case!(unmatched_close_brace, "E0101", "t\nR1 a 0 1k}\n");
case!(expr_missing_operand, "E0102", "t\nB1 a 0 I={V(a)*}\n");
case!(expr_missing_operator, "E0102", "t\nB1 a 0 I={2 V(a)}\n");
case!(
    expr_unclosed_paren,
    "E0102",
    "t\n.param x={(1+2}\nR1 a 0 {x}\n"
);
case!(
    expr_too_deep,
    "E0102",
    &format!("t\nR1 a 0 {{{}1{}}}\n", "(".repeat(300), ")".repeat(300))
);
case!(
    malformed_number_capacitor,
    "E0103",
    "t\nR1 a 0 1k\nC1 a 0 1.2.3u\n"
);
case!(malformed_number_resistor, "E0103", "t\nR1 a 0 4.7.1k\n");
case!(number_overflow, "E0103", "t\nR1 a 0 1e400\n");
case!(
    parameter_without_braces,
    "E0103",
    "t\n.param cval=1u\nR1 a 0 1k\nC1 a 0 cval\n"
);
case!(missing_nodes, "E0104", "t\nR1 a\n");
case!(b_source_without_expression, "E0104", "t\nB1 a 0 3*V(a)\n");
case!(unsupported_inductor, "E0105", "t\nR1 a 0 1k\nL1 a 0 1u\n");
case!(unsupported_diode, "E0105", "t\nR1 a 0 1k\nD1 a 0 dmod\n");
case!(
    unknown_directive_with_suggestion,
    "E0106",
    "t\nR1 a 0 1k\n.tram 0.1 10\n"
);
case!(
    sffm_source,
    "E0107",
    "t\nR1 a 0 1k\nV1 a 0 SFFM(0 1 1k 5 1)\n"
);
case!(
    behavioural_voltage_source,
    "E0107",
    "t\nR1 a 0 1k\nB1 a 0 V={2*V(a)}\n"
);
case!(orphan_continuation, "E0108", "t\n+ R1 a 0 1k\nR2 a 0 1k\n");
case!(
    model_parameter_without_value,
    "E0109",
    "t\n.model f power(w=3 alpha)\nR1 a 0 f\n"
);
case!(param_without_equals, "E0109", "t\n.param a 1\nR1 a 0 1k\n");
case!(op_with_arguments, "E0110", "t\nR1 a 0 1k\n.op all\n");
case!(
    subckt_without_ends,
    "E0141",
    "t\n.subckt div a b\nR1 a b 1k\n"
);
case!(
    include_missing_file,
    "E0003",
    "t\n.include \"no_such_file.cir\"\nR1 a 0 1k\n"
);
case!(
    include_cycle,
    "E0002",
    "t\n.include \"cycle_a.inc\"\nR9 a 0 1k\n"
);

// ---------------------------------------------------------- elaboration errors

case!(
    other_node_voltage,
    "E0201",
    "t\nR1 a 0 1k\nR2 b 0 1k\nB1 a 0 I={V(b)*2}\n"
);
case!(
    node_potentials_not_branch,
    "E0201",
    "t\nR1 a 0 1k\nR2 b 0 1k\nB1 a b I={tanh(V(a)+V(b))}\n"
);
case!(
    unknown_parameter_in_braces,
    "E0202",
    "t\n.param gain=2\nR1 a 0 {gian*1k}\n"
);
case!(
    unknown_function,
    "E0203",
    "t\nR1 a 0 1k\nB1 a 0 I={tnah(V(a))}\n"
);
case!(
    builtin_arity,
    "E0204",
    "t\nR1 a 0 1k\nB1 a 0 I={pwr(V(a))}\n"
);
case!(
    func_arity,
    "E0204",
    "t\n.func f(x,y) {x*y}\nR1 a 0 1k\nB1 a 0 I={f(V(a))}\n"
);
case!(
    unknown_model_with_suggestion,
    "E0205",
    "t\n.model fte power(w=1 alpha=0.5)\nR1 a 0 fet\n"
);
case!(
    unknown_family,
    "E0206",
    "t\n.model f powr(w=1 alpha=0.5)\nR1 a 0 f\n"
);
case!(
    unknown_model_parameter,
    "E0207",
    "t\n.model f power(w=1 alpah=0.5)\nR1 a 0 f\n"
);
case!(
    unknown_instance_parameter,
    "E0207",
    "t\n.model f power(w=1 alpha=0.5)\nR1 a 0 f beta=2\n"
);
case!(
    alpha_not_positive,
    "E0208",
    "t\n.model f power(w=1 alpha=0.5)\nR1 a 0 f alpha=-0.5\n"
);
case!(not_finite_value, "E0209", "t\n.param z=0\nR1 a 0 {1/z}\n");
case!(
    param_cycle,
    "E0210",
    "t\n.param a={b+1} b={2*a}\nR1 n 0 {a}\n"
);
case!(
    recursive_func,
    "E0211",
    "t\n.func f(x) {1+f(x)}\nR1 a 0 1k\nB1 a 0 I={f(V(a))}\n"
);
case!(
    duplicate_element,
    "E0212",
    "t\nR1 a 0 1k\nR1 a b 2k\nR2 b 0 1k\n"
);
case!(
    capacitor_ground_to_ground,
    "E0213",
    "t\nR1 a b 1k\nR2 b 0 1k\nC1 0 0 1u\n"
);
case!(zero_resistance, "E0214", "t\nR1 a 0 0\n");
case!(shorted_edge, "E0215", "t\nR1 a a 1k\nR2 a 0 1k\n");
case!(ic_unknown_node, "E0216", "t\nR1 out 0 1k\n.ic V(otu)=1\n");
case!(
    dc_unknown_source,
    "E0217",
    "t\nV1 a 0 1\nR1 a 0 1k\n.dc V2 0 1 0.1\n"
);
case!(
    dc_bad_step,
    "E0217",
    "t\nV1 a 0 1\nR1 a 0 1k\n.dc V1 0 1 -0.1\n"
);
case!(tran_bad_tstep, "E0218", "t\nR1 a 0 1k\n.tran 0 10\n");
case!(tran_bad_tstop, "E0218", "t\nR1 a 0 1k\n.tran 0.1 10 20\n");
case!(
    current_probe,
    "E0219",
    "t\nV1 b 0 1\nR1 b 0 1k\nR2 a 0 1k\nB1 a 0 I={2*I(V1)}\n"
);
case!(voltage_in_param, "E0220", "t\n.param x={V(a)}\nR1 a 0 1k\n");
case!(
    pwl_bad_points,
    "E0221",
    "t\nR1 a 0 1k\nB1 a 0 I={pwl(V(a), 0,0, -1,1)}\n"
);
case!(
    unknown_node_in_probe,
    "E0222",
    "t\nR1 a 0 1k\nB1 a 0 I={V(aa)*2}\n"
);
case!(
    bad_option_value,
    "E0223",
    "t\nR1 a 0 1k\n.options reltol=2\n"
);
case!(
    missing_model_parameter,
    "E0224",
    "t\n.model f power(w=1)\nR1 a 0 f\n"
);
case!(
    pwl_table_missing,
    "E0226",
    "t\n.model fe pwl file=\"no_such_table.csv\"\nR1 a 0 fe\n"
);
case!(no_nodes, "E0227", "t\n.op\n");

// ------------------------------------------------------------------- warnings

case!(
    control_block_ignored,
    "W0101",
    "t\nR1 a 0 1k\n.control\nop\n.endc\n"
);
case!(
    nonzero_at_origin,
    "W0201",
    "t\nR1 a 0 1k\nB1 a 0 I={1+V(a)}\n"
);
case!(
    unknown_option_with_suggestion,
    "W0203",
    "t\nR1 a 0 1k\n.options reltl=1e-4\n"
);

// ------------------------------------------- no follow-on errors after an error

case!(
    broken_element_no_cascade,
    "E0103",
    "t\nR1 a 0 1k\nC1 b 0 1.2.3u\nR2 b 0 {2*}\n.ic V(b)=1\n"
);
case!(
    broken_model_no_cascade,
    "E0101",
    "t\n.model f power(w={1 alpha=0.5)\nR1 a 0 f\nR2 a 0 f w=2\n"
);

case!(
    func_expansion_too_large,
    "E0225",
    "t\n.func d0(x) {x+x}\n.func d1(x) {d0(x)*d0(x)}\n.func d2(x) {d1(x)*d1(x)}\n.func d3(x) {d2(x)*d2(x)}\n.func d4(x) {d3(x)*d3(x)}\n.func d5(x) {d4(x)*d4(x)}\n.func d6(x) {d5(x)*d5(x)}\n.func d7(x) {d6(x)*d6(x)}\n.func d8(x) {d7(x)*d7(x)}\n.func d9(x) {d8(x)*d8(x)}\n.func d10(x) {d9(x)*d9(x)}\n.func d11(x) {d10(x)*d10(x)}\n.func d12(x) {d11(x)*d11(x)}\n.func d13(x) {d12(x)*d12(x)}\n.func d14(x) {d13(x)*d13(x)}\n.func d15(x) {d14(x)*d14(x)}\n.func d16(x) {d15(x)*d15(x)}\n.func d17(x) {d16(x)*d16(x)}\nR1 a 0 1k\nB1 a 0 I={d17(V(a))}\n"
);
case!(
    param_definitions_not_separated,
    "E0102",
    "t\n.param a=(1)b=2\nR1 n 0 1k\n"
);
case!(node_without_edge, "W0202", "t\nV1 a 0 1\nR1 b 0 1k\n");
case!(
    parameter_redefined,
    "W0204",
    "t\n.param g=1\n.param g=2\nR1 a 0 {g}\n"
);
case!(zero_capacitance, "W0206", "t\nR1 a 0 1k\nC1 a 0 0\n");
