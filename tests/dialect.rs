//! Small ngspice incompatibilities that used to reject real decks: resistor
//! models, one-argument max(), a title that looks like a card, summaries of
//! large decks, and clear messages for what is outside sncircuit's networks.

mod common;

use common::*;

fn deck(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn resistor_models_and_one_argument_max() {
    let dir = tempfile::tempdir().unwrap();
    // R1 takes the model's r, R2 its own value; max(x) is x.
    let p = deck(
        dir.path(),
        "r.cir",
        "r model\n.model rmod R(r=2k tc1=0.001)\n.param big={max(3k)}\nV1 a 0 1\nR1 a b rmod\nR2 b c 1k rmod\nR3 c 0 {big}\n.op\n",
    );
    let r = run(&["-q", "op", "--json", s(&p)]);
    r.ok();
    let j = r.json();
    // Series 2k + 1k + 3k from 1 V: the current is 1/6 mA exactly.
    let i = j["voltage_sources"][0][1].as_f64().unwrap();
    assert!((i - 1.0 / 6000.0).abs() < 1e-15, "I(V1) = {i}");
    // A family model with a value is an error; a resistor model without r
    // and without a value too.
    let p = deck(
        dir.path(),
        "bad.cir",
        "bad\n.model f power(w=1 alpha=0.5)\nR1 a 0 1k f\n",
    );
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("gives both a value and an edge-family model");
    let p = deck(
        dir.path(),
        "bad2.cir",
        "bad\n.model rm R(tc1=0)\nR1 a 0 rm\n",
    );
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("resistor `r1` has no resistance");
}

#[test]
fn a_first_line_like_a_card_is_the_title_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let p = deck(dir.path(), "t.cir", "R1 a 0 1k\nR2 a 0 1k\nV1 a 0 1\n");
    run(&["check", s(&p)])
        .ok()
        .stderr_has("warning[W0141]: the first line looks like a card, but it is the title");
    // An ordinary title gets no warning.
    let p = deck(
        dir.path(),
        "u.cir",
        "RC filter test 1\nR2 a 0 1k\nV1 a 0 1\n",
    );
    let r = run(&["check", s(&p)]);
    r.ok();
    assert!(!r.stderr.contains("W0141"), "{}", r.stderr);
}

#[test]
fn large_decks_are_summarised() {
    // 40 sources and 30 nodes without an edge: 8 sources named, 10 W0202
    // warnings and one summary.
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("many\nR0 a 0 1\n");
    for k in 0..40 {
        text.push_str(&format!("I{k} 0 a 1m\n"));
    }
    for k in 0..30 {
        text.push_str(&format!("V{k} n{k} 0 1\n"));
    }
    let p = deck(dir.path(), "m.cir", &text);
    let r = run(&["check", s(&p)]);
    r.ok();
    assert!(
        r.stdout.contains("… and 62 more (30 V, 40 I in all)"),
        "{}",
        r.stdout
    );
    assert_eq!(
        r.stderr.matches("warning[W0202]").count(),
        11,
        "{}",
        r.stderr
    );
    assert!(r.stderr.contains("… and 20 more nodes have no edge"));
}

#[test]
fn inductors_and_ac_are_outside_the_networks() {
    let dir = tempfile::tempdir().unwrap();
    let p = deck(
        dir.path(),
        "l.cir",
        "l\nL1 a 0 1m\nR1 a 0 1\n.ac dec 10 1 1k\n",
    );
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("inductors (L) are outside sncircuit's networks")
        .stderr_has("replace it by a 0 V source")
        .stderr_has("analysis `.ac` is outside sncircuit's networks");
}
