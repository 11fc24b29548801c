//! Hand-written ngspice-style decks elaborate without errors and mean what
//! they say: nodes, edges and their families and parameters, capacitances,
//! initial conditions, analyses and options. Malformed variants of the same
//! deck are rejected with an error at the offending text.
//!
//! Values written in decimal (2.2k, 4.7MEG, 0.4) are compared with a relative
//! tolerance of 1e-12: the parser multiplies the mantissa by the scale factor
//! (2.2 × 1e3), which may differ from the literal 2200 in the last bit.

use sncircuit_model::{elaborate, Analysis, Circuit, EdgeOrigin, Family, SourceKind, Term};
use sncircuit_netlist::{parse_str, Parsed};

const TOL: f64 = 1e-12;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOL * a.abs().max(b.abs())
}

macro_rules! assert_close {
    ($a:expr, $b:expr) => {{
        let (a, b): (f64, f64) = ($a, $b);
        assert!(close(a, b), "{} = {a}, expected {b}", stringify!($a));
    }};
}

/// Elaborates a deck that must have no diagnostics at all (not even warnings).
fn clean(text: &str) -> Circuit {
    let parsed = parse_str("deck.cir", text, None);
    let e = elaborate(&parsed);
    assert!(
        e.diagnostics.is_empty(),
        "unexpected diagnostics:\n{}",
        render(&parsed, &e.diagnostics)
    );
    e.circuit.expect("a circuit")
}

fn render(parsed: &Parsed, d: &[sncircuit_netlist::Diagnostic]) -> String {
    d.iter().map(|d| d.render(&parsed.sources, false)).collect()
}

fn param(c: &Circuit, edge: &str, name: &str) -> f64 {
    let e = &c.edges[c.edge(edge).unwrap_or_else(|| panic!("no edge {edge}"))];
    e.func
        .params()
        .iter()
        .find(|(k, _)| *k == name)
        .unwrap_or_else(|| panic!("{edge} ({}) has no parameter {name}", e.func.describe()))
        .1
}

fn family(c: &Circuit, edge: &str) -> Family {
    c.edges[c.edge(edge).unwrap()].func.family()
}

const DECK: &str = "\
Signed RC network, ngspice style
* A full-line comment.
.options reltol=1e-5 abstol=1e-13 vntol=1e-8 itl1=200
.param w1=3 a1=0.4 rload=2.2k
+ cnode=10u
.func lin(x) {2*x}
* The power-law edge of the paper, written as ngspice users write it:
B1 v1 v2 I={w1*pwr(V(v1,v2),a1)}
B2 v2 0 I={3*pwr(V(v2),0.4)} ; an inline comment with a stray {
B3 v3 v2 I={lin(V(v3,v2))} $a dollar comment
B4 v3 0
+ I={tanh(V(v3))}
R1 v1 0 {rload}
R2 v3 0 4.7MEG
C1 v1 0 {cnode}
C2 v2 0 2.2nF
V1 v4 0 DC 1.5
R3 v4 v1 1kOhm // a C++-style comment, as ngspice allows
I1 0 v3 100u
.ic V(v1)=1 V(v2)=-0.5
+ V(v3)={w1/10}
.op
.dc V1 0 5 0.25
.tran 1u 5m 0 10u uic
.end
* after .end: ignored
R99 x y z
";

#[test]
fn full_deck_means_what_it_says() {
    let c = clean(DECK);
    assert_eq!(c.title, "Signed RC network, ngspice style");
    let names: Vec<&str> = c.nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["v1", "v2", "v3", "v4"]);
    let edges: Vec<&str> = c.edges.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(edges, ["b1", "b2", "b3", "b4", "r1", "r2", "r3"]);
    assert_eq!((c.vsources.len(), c.isources.len()), (1, 1));

    // B1 v1 v2 I={w1*pwr(V(v1,v2),a1)}: the power family, w=3, alpha=0.4.
    let b1 = &c.edges[0];
    assert_eq!((b1.a, b1.b), (Term::Node(0), Term::Node(1)));
    assert_eq!(b1.func.family(), Family::Power);
    assert_eq!(b1.origin, EdgeOrigin::Behavioural { recognised: true });
    assert_close!(param(&c, "b1", "w"), 3.0);
    assert_close!(param(&c, "b1", "alpha"), 0.4);
    assert_close!(b1.func.eval(2.0), 3.0 * 2f64.powf(0.4));
    assert_close!(b1.func.eval(-2.0), -3.0 * 2f64.powf(0.4));
    // B2 to ground, same law.
    assert_eq!((c.edges[1].a, c.edges[1].b), (Term::Node(1), Term::Ground));
    assert_eq!(family(&c, "b2"), Family::Power);
    assert_close!(param(&c, "b2", "w"), 3.0);
    assert_close!(param(&c, "b2", "alpha"), 0.4);
    // B3 through a .func: linear with w = 2.
    assert_eq!(family(&c, "b3"), Family::Linear);
    assert_close!(param(&c, "b3", "w"), 2.0);
    // B4 continued on a + line: an expression edge.
    assert_eq!(family(&c, "b4"), Family::Expr);
    assert_eq!(
        c.edges[3].origin,
        EdgeOrigin::Behavioural { recognised: false }
    );
    assert_close!(c.edges[3].func.eval(0.5), 0.5f64.tanh());
    // Resistors: conductances 1/R with engineering suffixes and units.
    assert_eq!(c.edges[4].origin, EdgeOrigin::Resistor);
    assert_close!(param(&c, "r1", "w"), 1.0 / 2.2e3);
    assert_close!(param(&c, "r2", "w"), 1.0 / 4.7e6);
    assert_close!(param(&c, "r3", "w"), 1.0 / 1e3);

    // Capacitances: C cards (10u through .param, 2.2nF with a unit); v3 and
    // v4 keep the default 1 F.
    let cap = |n: &str| &c.nodes[c.node(n).unwrap()];
    assert_close!(cap("v1").capacitance, 10e-6);
    assert!(cap("v1").cap_explicit);
    assert_close!(cap("v2").capacitance, 2.2e-9);
    assert_eq!(cap("v3").capacitance, 1.0);
    assert!(!cap("v3").cap_explicit);

    // .ic over a continuation line, with an expression.
    assert_eq!(cap("v1").ic, Some(1.0));
    assert_eq!(cap("v2").ic, Some(-0.5));
    assert_close!(cap("v3").ic.unwrap(), 0.3);
    assert_eq!(cap("v4").ic, None);

    // Sources: V1 v4 0 DC 1.5; I1 0 v3 100u (flows from ground to v3).
    assert_eq!(c.vsources[0].name, "v1");
    assert_eq!(
        (c.vsources[0].pos, c.vsources[0].neg),
        (Term::Node(3), Term::Ground)
    );
    assert_eq!(c.vsources[0].value, 1.5);
    assert_eq!(
        (c.isources[0].pos, c.isources[0].neg),
        (Term::Ground, Term::Node(2))
    );
    assert_close!(c.isources[0].value, 100e-6);

    // Analyses in card order.
    assert_eq!(c.analyses.len(), 3);
    assert_eq!(c.analyses[0], Analysis::Op);
    match &c.analyses[1] {
        Analysis::Dc {
            source,
            kind,
            index,
            start,
            stop,
            step,
        } => {
            assert_eq!(
                (source.as_str(), *kind, *index),
                ("v1", SourceKind::Voltage, 0)
            );
            assert_eq!((*start, *stop, *step), (0.0, 5.0, 0.25));
        }
        a => panic!("expected .dc, got {a:?}"),
    }
    match &c.analyses[2] {
        Analysis::Tran {
            tstep,
            tstop,
            tstart,
            tmax,
            uic,
        } => {
            assert_close!(*tstep, 1e-6);
            assert_close!(*tstop, 5e-3);
            assert_eq!(*tstart, 0.0);
            assert_close!(tmax.unwrap(), 10e-6);
            assert!(*uic);
        }
        a => panic!("expected .tran, got {a:?}"),
    }

    // Options; the rest keep their SPICE defaults.
    assert_close!(c.options.reltol, 1e-5);
    assert_close!(c.options.abstol, 1e-13);
    assert_close!(c.options.vntol, 1e-8);
    assert_eq!(c.options.itl1, 200);
    assert_eq!(c.options.itl4, 10);
    assert_eq!(c.options.gmin, 1e-12);
}

/// The forms in which a power law is recognised, with the w and alpha they
/// mean (ψ(v) = w·sgn(v)·|v|^alpha).
#[test]
fn power_law_forms_are_recognised() {
    let cases: &[(&str, f64, f64)] = &[
        ("3*pwr(V(a,b),0.4)", 3.0, 0.4),
        ("pwr(V(a,b),0.4)*3", 3.0, 0.4),
        ("pwr(V(a,b),0.5)/4", 0.25, 0.5),
        ("-2*pwr(V(a,b),0.5)", -2.0, 0.5),
        ("pwr(V(a,b),0.8)", 1.0, 0.8),
        ("pwr(4*V(a,b),0.5)", 2.0, 0.5),
        ("-pwr(-V(b,a),0.25)", -1.0, 0.25),
        ("{w}*pwr(V(a,b),{al})", 1.5, 0.2),
    ];
    for &(expr, w, alpha) in cases {
        let c = clean(&format!(
            "t\n.param w=1.5 al=0.2\nB1 a b I={{{expr}}}\nR1 b 0 1\n"
        ));
        let f = &c.edges[0].func;
        assert_eq!(f.family(), Family::Power, "{expr}: {}", f.describe());
        assert_close!(param(&c, "b1", "w"), w);
        assert_close!(param(&c, "b1", "alpha"), alpha);
    }
    // Linear forms.
    for (expr, w) in [
        ("V(a,b)*3", 3.0),
        ("-V(b,a)", 1.0),
        ("V(a)-V(b)", 1.0),
        ("V(a,b)/4", 0.25),
    ] {
        let c = clean(&format!("t\nB1 a b I={{{expr}}}\nR1 b 0 1\n"));
        assert_eq!(c.edges[0].func.family(), Family::Linear, "{expr}");
        assert_close!(param(&c, "b1", "w"), w);
    }
    // Ground as the first terminal: V(0,a) is the branch voltage.
    let c = clean("t\nB1 0 a I={2*V(0,a)}\nR1 a 0 1\n");
    assert_eq!(c.edges[0].func.family(), Family::Linear);
    assert_close!(param(&c, "b1", "w"), 2.0);
    // Not a power law: an expression edge that evaluates the same way.
    let c = clean("t\nB1 a b I={pwr(V(a,b),0.4)+V(a,b)}\nR1 b 0 1\n");
    assert_eq!(c.edges[0].func.family(), Family::Expr);
    assert_close!(c.edges[0].func.eval(2.0), 2f64.powf(0.4) + 2.0);
}

#[test]
fn paper_netlists_elaborate() {
    let load = |text: &str| {
        let parsed = parse_str("paper.cir", text, None);
        let e = elaborate(&parsed);
        assert!(!e.has_errors(), "{}", render(&parsed, &e.diagnostics));
        e.circuit.unwrap()
    };
    let sec5 = load(include_str!("../../../netlists/paper/sec5.cir"));
    assert_eq!((sec5.nodes.len(), sec5.edges.len()), (11, 13));
    assert!(sec5.edges.iter().all(|e| e.func.family() == Family::Power));
    // Re1 v1 v2 fte w=3 alpha=0.4: instance parameters override the model's.
    assert_close!(param(&sec5, "re1", "w"), 3.0);
    assert_close!(param(&sec5, "re1", "alpha"), 0.4);
    assert_close!(param(&sec5, "re3", "alpha"), 0.2);
    // .ic continued on a + line reaches v11.
    assert_eq!(sec5.nodes[sec5.node("v11").unwrap()].ic, Some(-12.0));
    assert_eq!(sec5.nodes[sec5.node("v1").unwrap()].ic, Some(20.0));
    assert!(sec5.nodes.iter().all(|n| n.capacitance == 1.0));

    for (text, dz) in [
        (include_str!("../../../netlists/paper/example1.cir"), 4),
        (
            include_str!("../../../netlists/paper/example1-deadzone.cir"),
            5,
        ),
    ] {
        let c = load(text);
        assert_eq!((c.nodes.len(), c.edges.len()), (6, 9));
        let counts = c.family_counts();
        assert!(counts.contains(&(Family::DeadZone, dz)), "{counts:?}");
        assert!(counts.contains(&(Family::Linear, 9 - dz)), "{counts:?}");
        assert!(c
            .analyses
            .iter()
            .any(|a| matches!(a, Analysis::Tran { .. })));
    }
    let c = load(include_str!("../../../netlists/paper/cocontent.cir"));
    assert_eq!((c.nodes.len(), c.edges.len(), c.vsources.len()), (3, 2, 1));
    assert_close!(param(&c, "re1", "w"), 0.5);
    assert_eq!(c.analyses, [Analysis::Op]);
}

/// Smaller dialect points: `.param` definitions separated by blanks or
/// commas, quoted expressions, case, `gnd`, `.title`, `.model` with and
/// without parentheses, a capacitor's `ic=`, ignored ngspice directives.
#[test]
fn dialect_details() {
    let c = clean(
        "first line is the title\n\
         .title Replaced title\n\
         .PARAM A = 1  B=2, C={A+B} d='C*2'\n\
         .model F POWER w={d} alpha=0.5\n\
         .model G linear(w=2)\n\
         RE1 N1 GND F\n\
         re2 n1 N2 g m=3\n\
         C5 N2 0 1p IC=0.25\n\
         B7 n2 0 I='V(N2)*B'\n\
         .end\n",
    );
    assert_eq!(c.title, "Replaced title");
    assert_eq!(c.nodes.len(), 2);
    assert_eq!(family(&c, "re1"), Family::Power);
    assert_close!(param(&c, "re1", "w"), 6.0);
    assert_eq!(c.edges[0].b, Term::Ground);
    // m multiplies the gain.
    assert_close!(param(&c, "re2", "w"), 6.0);
    let n2 = &c.nodes[c.node("n2").unwrap()];
    assert_close!(n2.capacitance, 1e-12);
    assert_eq!(n2.ic, Some(0.25));
    assert_close!(param(&c, "b7", "w"), 2.0);

    // Ignored ngspice directives and a .control block give warnings, not
    // errors; `.print tran v(a)` is an output request (no warning), `.save
    // all` is ignored (one warning).
    let parsed = parse_str(
        "d.cir",
        "t\nR1 a 0 1k\n.save all\n.print tran v(a)\n.control\nrun\nplot v(a)\n.endc\n.op\n",
        None,
    );
    let e = elaborate(&parsed);
    assert!(!e.has_errors(), "{}", render(&parsed, &e.diagnostics));
    let w: Vec<&str> = e.diagnostics.iter().map(|d| d.code).collect();
    assert_eq!(w, ["W0101", "W0101"]);
}

/// Each variant breaks one card of [`DECK`]; it must be rejected with the
/// given code at `line:col`, and the span must cover `text`.
#[test]
fn malformed_variants_are_rejected_where_they_are_wrong() {
    let cases: &[(&str, &str, &str, &str, &str)] = &[
        // (card to replace, replacement, code, line:col, text under the span)
        (
            "B1 v1 v2 I={w1*pwr(V(v1,v2),a1)}",
            "B1 v1 v2 I={w1*pwr(V(v1,v2),a1)",
            "E0101",
            "8:12",
            "{w1*pwr(V(v1,v2),a1)",
        ),
        (
            "B1 v1 v2 I={w1*pwr(V(v1,v2),a1)}",
            "B1 v1 v2 I={w1*pwr(V(v1,v3),a1)}",
            "E0201",
            "8:25",
            "v3",
        ),
        (
            "B1 v1 v2 I={w1*pwr(V(v1,v2),a1)}",
            "B1 v1 v2 I={w1*pwr(V(v1,v2),a1,2)}",
            "E0204",
            "8:16",
            "pwr(V(v1,v2),a1,2)",
        ),
        (
            "B1 v1 v2 I={w1*pwr(V(v1,v2),a1)}",
            "B1 v1 v2 I={w2*pwr(V(v1,v2),a1)}",
            "E0202",
            "8:13",
            "w2",
        ),
        ("+ cnode=10u", "+ cnode=", "E0109", "5:3", "cnode"),
        (
            "+ V(v3)={w1/10}",
            "+ V(v3)={w1/10",
            "E0101",
            "21:9",
            "{w1/10",
        ),
        (
            ".ic V(v1)=1 V(v2)=-0.5",
            ".ic V(v1)=1 V(v9)=-0.5",
            "E0216",
            "20:15",
            "v9",
        ),
        (
            ".tran 1u 5m 0 10u uic",
            ".tran 1u",
            "E0104",
            "24:1",
            ".tran 1u",
        ),
        (
            ".tran 1u 5m 0 10u uic",
            ".tran 1u 5m 6m",
            "E0218",
            "24:13",
            "6m",
        ),
        (".dc V1 0 5 0.25", ".dc V2 0 5 0.25", "E0217", "23:5", "V2"),
        (
            ".options reltol=1e-5 abstol=1e-13 vntol=1e-8 itl1=200",
            ".options reltol=0 abstol=1e-13",
            "E0223",
            "3:17",
            "0",
        ),
        ("C1 v1 0 {cnode}", "C1 v1 v1 {cnode}", "E0215", "15:7", "v1"),
        (
            "R2 v3 0 4.7MEG",
            "R2 v3 0 4.7MEG2",
            "E0103",
            "14:9",
            "4.7MEG2",
        ),
        ("R2 v3 0 4.7MEG", "R2 v3 0 0", "E0214", "14:9", "0"),
        (
            ".func lin(x) {2*x}",
            ".func lin(x) {2*}",
            "E0102",
            "6:16",
            "*",
        ),
        (
            "V1 v4 0 DC 1.5",
            "V1 v4 0 SFFM(0 1 1k)",
            "E0107",
            "17:9",
            "SFFM",
        ),
        (
            "R3 v4 v1 1kOhm // a C++-style comment, as ngspice allows",
            "L3 v4 v1 1u",
            "E0105",
            "18:1",
            "L3",
        ),
        ("I1 0 v3 100u", "I1 0 v3", "E0104", "19:1", "I1 0 v3"),
        ("\n.op\n", "\n.opp\n", "E0106", "22:1", ".opp"),
    ];
    for &(card, replacement, code, at, text) in cases {
        assert!(DECK.contains(card), "{card}");
        let deck = DECK.replacen(card, replacement, 1);
        let parsed = parse_str("deck.cir", &deck, None);
        let e = elaborate(&parsed);
        assert!(e.circuit.is_none(), "{replacement}: accepted");
        let errors: Vec<_> = e.diagnostics.iter().filter(|d| d.is_error()).collect();
        let all = render(&parsed, &e.diagnostics);
        assert_eq!(errors.len(), 1, "{replacement}: one error expected:\n{all}");
        let d = errors[0];
        assert_eq!(d.code, code, "{replacement}:\n{all}");
        let span = d.span.expect("located");
        assert_eq!(
            parsed.sources.location(span),
            format!("deck.cir:{at}"),
            "{replacement}:\n{all}"
        );
        assert_eq!(parsed.sources.snippet(span), text, "{replacement}:\n{all}");
        assert!(d.help.is_some(), "{replacement}: no help:\n{all}");
    }
}

/// Values as ngspice reads them: `R1 a 0 VALUE` across a 1 V source draws
/// a current equal to the conductance, which ngspice prints with 15 digits
/// (`set numdgt=15`); the tolerance 1e-9 relative covers that printing and
/// ngspice's decimal parsing (accurate to an ulp). Skipped (with a message)
/// when ngspice is not on PATH.
#[test]
fn values_read_as_ngspice_reads_them() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let available = Command::new("ngspice")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !available {
        println!("SKIPPED: `ngspice` is not on PATH (apt install ngspice)");
        return;
    }
    // Tails of `R1 a 0 ...`: suffixes, units, comments, continuations, forms.
    let values = [
        "2.2k",
        "4.7MEG",
        "4.7meg",
        "1M",
        "1m",
        "1meter",
        "1mil",
        "10kOhm",
        "1.5e-3k",
        "2.5e3u",
        "1e-3meg",
        "1f",
        "1a",
        "1A",
        "1x",
        "3t",
        "2g",
        "47n",
        "100p",
        "2 m=2",
        "r=5",
        "3 $c",
        "3 ; c",
        "3 // c",
        "'2*3'",
        "{2*3}",
        "{p*2}",
        "{1k/p}",
        "\n+ 7",
        "7\n* comment between\n+ m=7",
        "{pwr(-2,2)+1}",
        "{pow(-2,3)+10}",
    ];
    for v in values {
        let card = format!(".param p=4\nV1 a 0 DC 1\nR1 a 0 {v}\n");
        let deck = format!("values\n{card}.control\nset numdgt=15\nop\nprint i(V1)\n.endc\n.end\n");
        let mut child = Command::new("ngspice")
            .arg("-b")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        child
            .stdin
            .take()
            .unwrap()
            .write_all(deck.as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let theirs = -text
            .lines()
            .find_map(|l| l.trim().strip_prefix("i(v1) = "))
            .and_then(|s| s.trim().parse::<f64>().ok())
            .unwrap_or_else(|| panic!("ngspice did not run `R1 a 0 {v}`:\n{text}"));
        let c = clean(&format!("values\n{card}"));
        let ours = param(&c, "r1", "w");
        assert!(
            (ours - theirs).abs() <= 1e-9 * theirs.abs(),
            "R1 a 0 {v:?}: sncircuit conductance {ours:e}, ngspice {theirs:e}"
        );
    }
}
